<launch>
  <!-- The simulated lab: sim_bridge (MuJoCo world + mocap + LiDAR + /clock) in place of the Husky and the
       motion-capture system, with the same nodes as on the robot. `mobipush ros-sim` runs this file. -->
  <arg name="profile" default="sim"/>            <!-- sim | real: limits and noise (config/PROFILE.yaml) -->
  <arg name="goal" default="3,0"/>
  <!-- true: the controller starts without a goal and serves goal_pose / push_goal (mobipush ros-lab) -->
  <arg name="serve_goals" default="false"/>
  <arg name="seed" default="0"/>
  <arg name="controller" default="mppi"/>
  <arg name="samples" default="256"/>
  <arg name="model" default="default"/>
  <arg name="obj" default="box"/>
  <arg name="scene" default=""/>
  <arg name="out" default="ros-data"/>
  <arg name="rate" default="1.0"/>
  <arg name="timeout" default="30.0"/>
  <arg name="exit_when_saved" default="true"/>
  <arg name="latency_log" default=""/>
  <arg name="frame_log" default=""/>      <!-- sim_bridge: wall-clock time of each mocap frame (latency checks) -->
  <!-- with a scene: "scan" maps the obstacles from the simulated LiDAR in a corridor_planner node and the
       controller plans on its costmap; "" lets the controller plan on the scene's known obstacles -->
  <arg name="corridor_from" default=""/>
  <arg name="threads" default="1"/>       <!-- the controller's torch threads: N, or auto (chosen per push) -->
  <arg name="live_port" default="0"/>     <!-- e.g. 8765: the controller streams the push to Foxglove -->
  <!-- CPU pinning (taskset lists, e.g. "0" and "1"): the controller on a core of its own; "" leaves it to the OS -->
  <arg name="controller_cpus" default=""/>
  <arg name="lab_cpus" default=""/>
  <arg name="controller_prefix" value="$(eval ('taskset -c ' + str(controller_cpus)) if str(controller_cpus) != '' else '')"/>
  <arg name="lab_prefix" value="$(eval ('taskset -c ' + str(lab_cpus)) if str(lab_cpus) != '' else '')"/>

  <param name="/use_sim_time" value="true"/>
  <rosparam command="load" file="$(find mobipush_ros)/config/$(arg profile).yaml"/>

  <node pkg="mobipush_ros" type="sim_bridge" name="sim_bridge" output="log" launch-prefix="$(arg lab_prefix)">
    <param name="goal" value="$(arg goal)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="obj" value="$(arg obj)"/>
    <param name="scene" value="$(arg scene)"/>
    <param name="rate" value="$(arg rate)"/>
    <param name="frame_log" value="$(arg frame_log)"/>
  </node>
  <node pkg="mobipush_ros" type="state_estimator" name="state_estimator" output="log"
        launch-prefix="$(arg lab_prefix)">
    <param name="obj" value="$(arg obj)"/>
  </node>
  <node pkg="mobipush_ros" type="push_controller" name="push_controller" output="log"
        launch-prefix="$(arg controller_prefix)">
    <param unless="$(arg serve_goals)" name="goal" value="$(arg goal)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="controller" value="$(arg controller)"/>
    <param name="samples" value="$(arg samples)"/>
    <param name="model" value="$(arg model)"/>
    <param name="obj" value="$(arg obj)"/>
    <param name="scene" value="$(arg scene)"/>
    <param name="timeout" value="$(arg timeout)"/>
    <param name="latency_log" value="$(arg latency_log)"/>
    <param name="live_port" value="$(arg live_port)"/>
    <param name="threads" value="$(arg threads)" type="str"/>
    <param if="$(eval corridor_from != '')" name="costmap_topic" value="costmap"/>
    <param if="$(eval corridor_from != '')" name="scene" value=""/>
  </node>
  <node if="$(eval corridor_from != '')" pkg="mobipush_ros" type="corridor_planner" name="corridor_planner"
        output="log">
    <param name="source" value="$(arg corridor_from)"/>
    <param name="scene" value="$(arg scene)"/>
  </node>
  <!-- required: once it has saved the episode (exit_when_saved), roslaunch stops the whole lab -->
  <node pkg="mobipush_ros" type="data_saver" name="data_saver" output="log" required="true"
        launch-prefix="$(arg lab_prefix)">
    <param name="out" value="$(arg out)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="obj" value="$(arg obj)"/>
    <param name="scene" value="$(arg scene)"/>
    <param name="exit_when_saved" value="$(arg exit_when_saved)"/>
  </node>
</launch>
