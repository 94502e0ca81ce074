<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kohonav_controller</name>
  <version>0.1.0</version>
  <description>The kohonav controller node: the learning Kohonen controller (or another learner) behind the step protocol, publishing moves and the halt beacon.</description>
  <maintainer email="maintainers@example.invalid">kohonav maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- The node speaks kohonav_msgs over DDS (its Rust types are the crate msgs/); the ROS
       package is what rclpy tools and ros2 interface need beside it. -->
  <exec_depend>kohonav_msgs</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
