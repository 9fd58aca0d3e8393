# Same fields as octomap_msgs/Octomap (not packaged by Debian).
Header header
# true: binary (free/occupied) serialisation, false: full probabilities.
bool binary
# Class id of the tree, e.g. "OcTree".
string id
float64 resolution
int8[] data
