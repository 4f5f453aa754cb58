"""Command-line tools (no rclpy needed)."""
