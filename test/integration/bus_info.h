/// \file
/// For rostest nodes: whether a node's publication has a connection to this node, as the
/// publishing node itself reports it (getBusInfo of its slave API). The subscriber side's
/// getNumPublishers() counts a publisher as soon as the connection is being set up, before
/// the publisher knows of it; a publisher that checks getNumSubscribers() (or a message sent
/// right then) can still miss this node. This is the publisher's side of the connection.
#pragma once

#include <string>

#include <ros/master.h>
#include <ros/network.h>
#include <ros/ros.h>
#include <xmlrpcpp/XmlRpc.h>

namespace active_mvs_test {

/// True when `node` (e.g. "/volumetric_node") has a connection that publishes `topic`
/// (resolved, e.g. "/octomap/frontiers") to this node.
inline bool publisherConnectedToMe(const std::string& node, const std::string& topic) {
  XmlRpc::XmlRpcValue args, result, payload;
  args[0] = ros::this_node::getName();
  args[1] = node;
  if (!ros::master::execute("lookupNode", args, result, payload, false)) return false;
  if (payload.getType() != XmlRpc::XmlRpcValue::TypeString) return false;
  std::string host;
  uint32_t port = 0;
  if (!ros::network::splitURI(static_cast<std::string>(payload), host, port)) return false;
  XmlRpc::XmlRpcClient client(host.c_str(), static_cast<int>(port), "/");
  XmlRpc::XmlRpcValue params, reply;
  params[0] = ros::this_node::getName();
  if (!client.execute("getBusInfo", params, reply) || client.isFault()) return false;
  // [code, status message, [[id, destination, direction, transport, topic, connected, ...]]]
  if (reply.getType() != XmlRpc::XmlRpcValue::TypeArray || reply.size() < 3) return false;
  XmlRpc::XmlRpcValue& links = reply[2];
  if (links.getType() != XmlRpc::XmlRpcValue::TypeArray) return false;
  for (int i = 0; i < links.size(); ++i) {
    XmlRpc::XmlRpcValue& l = links[i];
    if (l.getType() != XmlRpc::XmlRpcValue::TypeArray || l.size() < 5) continue;
    if (l[1].getType() != XmlRpc::XmlRpcValue::TypeString ||
        l[2].getType() != XmlRpc::XmlRpcValue::TypeString ||
        l[4].getType() != XmlRpc::XmlRpcValue::TypeString)
      continue;
    if (static_cast<std::string>(l[1]) == ros::this_node::getName() &&
        static_cast<std::string>(l[2]) == "o" && static_cast<std::string>(l[4]) == topic)
      return true;
  }
  return false;
}

}  // namespace active_mvs_test
