/// \file
/// For rostest nodes: whether a node's publication has a connection to this node, as the
/// publishing node itself reports it (getBusInfo of its slave API), and how many messages of
/// a topic a node has received (getBusStats). The subscriber side's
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

/// The XML-RPC client of `node`'s slave API, or false when the master does not know it.
inline bool slaveOf(const std::string& node, std::string* host, uint32_t* port) {
  XmlRpc::XmlRpcValue args, result, payload;
  args[0] = ros::this_node::getName();
  args[1] = node;
  if (!ros::master::execute("lookupNode", args, result, payload, false)) return false;
  if (payload.getType() != XmlRpc::XmlRpcValue::TypeString) return false;
  return ros::network::splitURI(static_cast<std::string>(payload), *host, *port);
}

/// How many messages of `topic` (resolved) `node` has read off its connections, as it
/// reports them itself (getBusStats), or -1 when it cannot be asked. roscpp reads every
/// connection in one thread and queues a message's callback right after counting it, so a
/// message sent after this count went up is handled after the one counted, on any topic.
inline long messagesReceived(const std::string& node, const std::string& topic) {
  std::string host;
  uint32_t port = 0;
  if (!slaveOf(node, &host, &port)) return -1;
  XmlRpc::XmlRpcClient client(host.c_str(), static_cast<int>(port), "/");
  XmlRpc::XmlRpcValue params, reply;
  params[0] = ros::this_node::getName();
  if (!client.execute("getBusStats", params, reply) || client.isFault()) return -1;
  if (reply.getType() != XmlRpc::XmlRpcValue::TypeArray) return -1;
  // [code, status message, [publications, subscriptions, services]], or (roscpp) the
  // stats themselves: [publications, subscriptions, ...].
  XmlRpc::XmlRpcValue stats = reply;
  if (reply.size() == 3 && reply[0].getType() == XmlRpc::XmlRpcValue::TypeInt) stats = reply[2];
  if (stats.getType() != XmlRpc::XmlRpcValue::TypeArray || stats.size() < 2) return -1;
  XmlRpc::XmlRpcValue& subscriptions = stats[1];
  if (subscriptions.getType() != XmlRpc::XmlRpcValue::TypeArray) return -1;
  long total = 0;
  for (int i = 0; i < subscriptions.size(); ++i) {
    // [topic, [[connection id, bytes, messages, drops, connected], ...]]
    XmlRpc::XmlRpcValue& s = subscriptions[i];
    if (s.getType() != XmlRpc::XmlRpcValue::TypeArray || s.size() < 2 ||
        s[0].getType() != XmlRpc::XmlRpcValue::TypeString ||
        static_cast<std::string>(s[0]) != topic || s[1].getType() != XmlRpc::XmlRpcValue::TypeArray)
      continue;
    for (int j = 0; j < s[1].size(); ++j) {
      XmlRpc::XmlRpcValue& c = s[1][j];
      if (c.getType() == XmlRpc::XmlRpcValue::TypeArray && c.size() >= 3 &&
          c[2].getType() == XmlRpc::XmlRpcValue::TypeInt)
        total += static_cast<int>(c[2]);
    }
  }
  return total;
}

/// True when `node` (e.g. "/volumetric_node") has a connection that publishes `topic`
/// (resolved, e.g. "/octomap/frontiers") to this node.
inline bool publisherConnectedToMe(const std::string& node, const std::string& topic) {
  std::string host;
  uint32_t port = 0;
  if (!slaveOf(node, &host, &port)) return false;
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
