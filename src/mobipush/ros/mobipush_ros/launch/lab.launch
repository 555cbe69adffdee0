<launch>
  <!-- The real lab: your motion-capture driver and the Husky base run elsewhere (their own launch files);
       this starts the state estimator, the push controller and the data saver (config/real.yaml).
       Send a goal with:  rostopic pub -1 /push_goal geometry_msgs/PointStamped '{point: {x: 3.0, y: 0.0}}'  -->
  <arg name="profile" default="real"/>
  <arg name="robot_pose" default="/mocap_node/robot/pose"/>    <!-- your mocap's topics for the two rigid bodies -->
  <arg name="object_pose" default="/mocap_node/object/pose"/>
  <arg name="cmd_vel" default="/husky_velocity_controller/cmd_vel"/>
  <arg name="controller" default="mppi"/>
  <arg name="model" default="default"/>
  <arg name="obj" default="box"/>
  <arg name="out" default="$(env HOME)/mobipush-data"/>

  <rosparam command="load" file="$(find mobipush_ros)/config/$(arg profile).yaml"/>
  <remap from="/mocap_node/robot/pose" to="$(arg robot_pose)"/>
  <remap from="/mocap_node/object/pose" to="$(arg object_pose)"/>
  <remap from="cmd_vel" to="$(arg cmd_vel)"/>

  <node pkg="mobipush_ros" type="state_estimator" name="state_estimator" output="screen">
    <param name="obj" value="$(arg obj)"/>
  </node>
  <node pkg="mobipush_ros" type="push_controller" name="push_controller" output="screen">
    <param name="controller" value="$(arg controller)"/>
    <param name="model" value="$(arg model)"/>
    <param name="obj" value="$(arg obj)"/>
  </node>
  <node pkg="mobipush_ros" type="data_saver" name="data_saver" output="screen">
    <param name="out" value="$(arg out)"/>
    <param name="obj" value="$(arg obj)"/>
  </node>
</launch>
