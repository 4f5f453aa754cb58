"""ROS 2 nodes: thin shells (parameters, topics, services) around the plain modules."""
