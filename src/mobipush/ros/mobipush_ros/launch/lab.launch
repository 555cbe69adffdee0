<launch>
  <!-- The real lab: your motion-capture driver and the Husky base run elsewhere (their own launch files);
       this starts the state estimator, the push controller and the data saver (config/real.yaml).
       Send a goal with:  rostopic pub -1 /push_goal geometry_msgs/PointStamped '{point: {x: 3.0, y: 0.0}}'  -->
  <arg name="profile" default="real"/>
  <arg name="robot_pose" default="/mocap_node/robot/pose"/>    <!-- your mocap's topics for the two rigid bodies -->
  <arg name="object_pose" default="/mocap_node/object/pose"/>
  <arg name="cmd_vel" default="/husky_velocity_controller/cmd_vel"/>
  <!-- empty: the value of the YAML files (controller mppi, model default, obj box) -->
  <arg name="controller" default=""/>
  <arg name="model" default=""/>
  <arg name="obj" default=""/>
  <arg name="out" default="$(env HOME)/mobipush-data"/>

  <arg name="params" default=""/>   <!-- your copy of config/real.yaml: loaded after the profile, so it wins -->

  <rosparam command="load" file="$(find mobipush_ros)/config/$(arg profile).yaml"/>
  <rosparam if="$(eval params != '')" command="load" file="$(arg params)"/>
  <remap from="/mocap_node/robot/pose" to="$(arg robot_pose)"/>
  <remap from="/mocap_node/object/pose" to="$(arg object_pose)"/>
  <remap from="cmd_vel" to="$(arg cmd_vel)"/>

  <node pkg="mobipush_ros" type="state_estimator" name="state_estimator" output="screen">
    <param if="$(eval obj != '')" name="obj" value="$(arg obj)"/>
  </node>
  <node pkg="mobipush_ros" type="push_controller" name="push_controller" output="screen">
    <param if="$(eval controller != '')" name="controller" value="$(arg controller)"/>
    <param if="$(eval model != '')" name="model" value="$(arg model)"/>
    <param if="$(eval obj != '')" name="obj" value="$(arg obj)"/>
  </node>
  <node pkg="mobipush_ros" type="data_saver" name="data_saver" output="screen">
    <param name="out" value="$(arg out)"/>
    <param if="$(eval obj != '')" name="obj" value="$(arg obj)"/>
  </node>
</launch>
