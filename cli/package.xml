<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>kohonav</name>
  <version>0.1.0</version>
  <description>
    kohonav's bringup: the launch files of the node stack (share/kohonav/launch/), ready-made
    rules files (share/kohonav/rules/), and the `kohonav` command line (launch, experiment,
    bag, network, security).
  </description>
  <maintainer email="maintainers@example.invalid">kohonav maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- What train.launch.yaml starts. -->
  <exec_depend>kohonav_msgs</exec_depend>
  <exec_depend>kohonav_simulator</exec_depend>
  <exec_depend>kohonav_controller</exec_depend>
  <exec_depend>kohonav_recorder</exec_depend>
  <exec_depend>kohonav_replay</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
