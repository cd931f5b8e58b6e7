"""rowsight.ros: the optional ROS 2 node (rclpy is imported only when it runs).

:mod:`rowsight.ros.pipeline` is the frame logic without ROS; :mod:`rowsight.ros.node` the rclpy wrapper
(``python -m rowsight.ros.node``).
"""
