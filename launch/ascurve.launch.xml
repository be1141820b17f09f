<!-- The three ascurve_ros nodes with one parameter file (the paper's setup by default).
     ros2 launch ascurve_ros ascurve.launch.xml
     ros2 launch ascurve_ros ascurve.launch.xml setup:=xy_stage   (config/xy_stage.yaml)
     ros2 launch ascurve_ros ascurve.launch.xml params_file:=$(ros2 pkg prefix ascurve_ros)/share/ascurve_ros/config/paper_setup_fn_error.yaml -->
<launch>
  <arg name="setup" default="paper_setup"
       description="Which config/&lt;setup&gt;.yaml to use: paper_setup, paper_setup_fn_error, xy_stage"/>
  <arg name="params_file" default="$(find-pkg-share ascurve_ros)/config/$(var setup).yaml"
       description="Parameter file for the three nodes (overrides setup)"/>
  <arg name="namespace" default="" description="Namespace of the three nodes and their topics"/>
  <group>
    <push-ros-namespace namespace="$(var namespace)"/>
    <node pkg="ascurve_ros" exec="profile_server" name="profile_server" output="screen">
      <param from="$(var params_file)"/>
    </node>
    <node pkg="ascurve_ros" exec="servo_sim" name="servo_sim" output="screen">
      <param from="$(var params_file)"/>
    </node>
    <node pkg="ascurve_ros" exec="vibration_monitor" name="vibration_monitor" output="screen">
      <param from="$(var params_file)"/>
    </node>
  </group>
</launch>
