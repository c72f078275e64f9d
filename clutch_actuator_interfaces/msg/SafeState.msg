# A node of the graph entered its safe state, published on `safe_state`.
#
# Every node has one safe state (controller and CAN bridge: 0 V; supervisor:
# FAULT; plant simulator: 0 V applied) and announces each entry here, so that
# the supervisor latches FAULT EXTERNAL with the node's name and reason instead
# of learning of it only as silent sensors.

std_msgs/Header header

# Fully qualified name of the node, e.g. /clutch/controller.
string node

# Why: INTERNAL (an exception in a callback), a hardware fault, shutting down, ...
string reason

# Safe-state entries of this node so far (1 for the first).
uint32 count
