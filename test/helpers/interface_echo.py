"""Echo process for the DDS interface test.

Republishes every mrfdct_interfaces message from /mrfdct_test/in/<Name> on
/mrfdct_test/out/<Name>; serves the Identify and Shift actions on /mrfdct_test/<name>,
republishing each goal on /mrfdct_test/out/<Name>_Goal and answering with feedback and a
result filled from fixed seeds, so the other side can check every field of every part.
"""

import sys
from pathlib import Path

import rclpy
from rclpy.action import ActionServer
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from helpers.interface_values import ACTION_NAMES, MESSAGE_NAMES, fill  # noqa: E402

FEEDBACK_SEED = 11
RESULT_SEED = 12
QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


class InterfaceEcho(Node):
    def __init__(self):
        super().__init__('interface_echo')
        import mrfdct_interfaces.action as action
        import mrfdct_interfaces.msg as msg

        self._keep = []
        for name in MESSAGE_NAMES:
            cls = getattr(msg, name)
            pub = self.create_publisher(cls, f'/mrfdct_test/out/{name}', QOS)
            self._keep.append(self.create_subscription(
                cls, f'/mrfdct_test/in/{name}', pub.publish, QOS))
        for name in ACTION_NAMES:
            cls = getattr(action, name)
            goal_pub = self.create_publisher(cls.Goal, f'/mrfdct_test/out/{name}_Goal', QOS)
            self._keep.append(ActionServer(
                self, cls, f'/mrfdct_test/{name.lower()}', self._executor_for(cls, goal_pub)))

    @staticmethod
    def _executor_for(cls, goal_pub):
        def execute(goal_handle):
            goal_pub.publish(goal_handle.request)
            goal_handle.publish_feedback(fill(cls.Feedback(), FEEDBACK_SEED))
            goal_handle.succeed()
            return fill(cls.Result(), RESULT_SEED)
        return execute


def main(args=None):
    rclpy.init(args=args)
    node = InterfaceEcho()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
