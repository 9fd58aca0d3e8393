Header header
ViewTarget[] targets
