<?xml version="1.0"?>
<!-- The simulated Baxter workcell: kinematic mock + robot_state_publisher (mock_baxter.launch),
     the world (scripts/sim_world_node: scene, grasp physics, rendered left hand camera, truth),
     perception (perception.launch, with the hand detector), the arm controllers (controllers.launch)
     and, with gui:=true, rviz.
     Args:
       scene, variant        scene file (config/scenes/*.yaml) and one of its variants ('' = none)
     The world args below are passed to sim_world only when given ('' = not given: the node's
     own default, dualgrasp.sim.node_params.SimWorldParams):
       table_z               table surface height in base [m] (the scene's)
       table_below_camera    table this far below the hand camera at start [m] (the scene's)
       lighting              natural | lighting (= extra_light) (the scene's)
       seed                  sensor-noise seed (the scene's)
       camera_rate           rendered frames per second (the scene's camera rate)
       supersample           marker supersampling of the renderer (2 is cheaper)
       place_offset          intended grasp -> place displacement for the judge, e.g.
                             [0.0, 0.05, 0.0] (config/grasp.yaml plan/place_offset)
       perception, hands, controllers   include those parts (true)
       mode, n_frames, depth_model, camera_calibration   passed to perception.launch (mode and
                             camera_calibration to controllers.launch too: the left arm is planned
                             with the joint offsets of the camera calibration perception uses)
       sync_mode, ik, verify, arm_alignment   passed to controllers.launch (verify: the position verification,
                             arm_alignment: calibrate_arm_alignment's file; '' = grasp.yaml's)
       gui                   rviz (false) with config/sim.rviz: the robot, the TRUE table and bars
                             (/dualgrasp/sim/visualization) beside the estimated targets, the hand camera's detections
       control_nice          niceness of the mock and the controllers (-5; needs root, else 0)
       errors, errors_seed   error profile of the true robot and world (ideal, baxter, harsh or a YAML
                             file, config/sim_errors/) and its seed ('' = the mock's config: ideal,
                             the profile's seed); the mock and sim_world get the same values
       sim_time              the workcell on simulated time (true): scripts/sim_clock_node publishes
                             /clock in lockstep with the mock, the world, the arms' streams and
                             perception (dualgrasp.sim.lockstep); false: the wall clock
       sim_rate              real-time factor cap of the simulated clock ('' = none: as fast as the
                             CPU allows; 1.0 = wall speed)
     The mock's arms start at the controllers' start pose, read from config/grasp.yaml
     (plan/start_left, plan/start_right) by scripts/shipped_config: the left one looking down at
     the table. -->
<launch>
  <arg name="scene" default="$(find dualgrasp)/config/scenes/table1_NL_d3.yaml"/>
  <arg name="variant" default="p1_straight"/>
  <arg name="table_z" default=""/>
  <arg name="table_below_camera" default=""/>
  <arg name="lighting" default=""/>
  <arg name="seed" default=""/>
  <arg name="camera_rate" default=""/>
  <arg name="supersample" default=""/>
  <arg name="place_offset" default=""/>
  <arg name="perception" default="true"/>
  <arg name="hands" default="true"/>
  <arg name="controllers" default="true"/>
  <arg name="mode" default=""/>
  <arg name="n_frames" default=""/>
  <!-- '' = perception.yaml's depth/model_file (the shipped config/depth_model.yaml) -->
  <arg name="depth_model" default=""/>
  <!-- '' = perception.yaml's camera_calibration_file (calibrate_hand_camera's output; improved mode) -->
  <arg name="camera_calibration" default=""/>
  <arg name="sync_mode" default="stamp"/>
  <arg name="ik" default="local"/>
  <arg name="verify" default=""/>
  <!-- '' = grasp.yaml's controller/arm_alignment_file (calibrate_arm_alignment's output) -->
  <arg name="arm_alignment" default=""/>
  <arg name="gui" default="false"/>
  <!-- niceness of the mock and the controllers: the robot's joint control and the arms' streaming
       loops go ahead of rendering and perception when the CPU is short (needs root, else 0) -->
  <arg name="control_nice" default="-5"/>
  <arg name="errors" default=""/>
  <arg name="errors_seed" default=""/>
  <arg name="sim_time" default="true"/>
  <arg name="sim_rate" default=""/>

  <!-- ============ SIMULATED TIME: /clock in lockstep (dualgrasp.sim.lockstep) ============ -->
  <param name="/use_sim_time" value="$(arg sim_time)"/>
  <node if="$(arg sim_time)" pkg="dualgrasp" type="sim_clock_node" name="sim_clock" output="screen" required="true">
    <param name="lockstep" value="true"/>
    <!-- the clock starts once the robot takes part (the controllers wait for its joint states;
         the world joins when its scene is loaded: a trial starts at the world's reset) -->
    <param name="required" value="/mock_baxter/step"/>
    <param if="$(eval arg('sim_rate') != '')" name="rate" value="$(arg sim_rate)" type="double"/>
  </node>

  <!-- mock Baxter + URDF + robot_state_publisher -->
  <include file="$(find dualgrasp)/launch/mock_baxter.launch">
    <arg name="nice" value="$(arg control_nice)"/>
    <arg name="errors" value="$(arg errors)"/>
    <arg name="errors_seed" value="$(arg errors_seed)"/>
    <!-- every 100 Hz joint state goes to /tf: stamps 10 ms apart up to rounding would be dropped at
         100 Hz, and perception looks the camera pose up at the image stamps -->
    <arg name="state_frequency" value="1000.0"/>
  </include>
  <group ns="mock_baxter">
    <!-- the controllers' start pose, where it is defined (config/grasp.yaml plan/start_*) -->
    <param name="initial_positions/left" type="yaml"
           command="rosrun dualgrasp shipped_config grasp.yaml plan.start_left"/>
    <param name="initial_positions/right" type="yaml"
           command="rosrun dualgrasp shipped_config grasp.yaml plan.start_right"/>
  </group>

  <!-- the world: scene, grasp physics, hand camera, truth (dualgrasp/sim/*) -->
  <node pkg="dualgrasp" type="sim_world_node" name="sim_world" output="screen" required="true">
    <param name="scene" value="$(arg scene)"/>
    <param name="variant" value="$(arg variant)"/>
    <param if="$(eval arg('table_z') != '')" name="table_z" value="$(arg table_z)" type="double"/>
    <param if="$(eval arg('table_below_camera') != '')" name="table_below_camera"
           value="$(arg table_below_camera)" type="double"/>
    <param if="$(eval arg('lighting') != '')" name="lighting" value="$(arg lighting)"/>
    <param if="$(eval arg('seed') != '')" name="seed" value="$(arg seed)" type="int"/>
    <param if="$(eval arg('camera_rate') != '')" name="camera_rate" value="$(arg camera_rate)" type="double"/>
    <param if="$(eval arg('supersample') != '')" name="supersample" value="$(arg supersample)" type="int"/>
    <rosparam if="$(eval arg('place_offset') != '')" param="place_offset"
              subst_value="true">$(arg place_offset)</rosparam>
    <param if="$(eval arg('errors') != '')" name="errors" value="$(arg errors)" type="str"/>
    <param if="$(eval arg('errors_seed') != '')" name="errors_seed" value="$(arg errors_seed)" type="int"/>
  </node>

  <!-- ============ PERCEPTION: marker detector + target localizer (perception.launch) ============ -->
  <include if="$(arg perception)" file="$(find dualgrasp)/launch/perception.launch">
    <arg name="mode" value="$(arg mode)"/>
    <arg name="n_frames" value="$(arg n_frames)"/>
    <arg name="depth_model" value="$(arg depth_model)"/>
    <!-- with the hand detector (Eq. 11 selection) -->
    <arg name="hands" value="$(arg hands)"/>
    <arg name="camera_calibration" value="$(arg camera_calibration)"/>
  </include>

  <!-- ============ CONTROLLERS: main + auxiliary (controllers.launch) ============ -->
  <include if="$(arg controllers)" file="$(find dualgrasp)/launch/controllers.launch">
    <arg name="sync_mode" value="$(arg sync_mode)"/>
    <arg name="ik" value="$(arg ik)"/>
    <arg name="verify" value="$(arg verify)"/>
    <arg name="arm_alignment" value="$(arg arm_alignment)"/>
    <arg name="nice" value="$(arg control_nice)"/>
    <!-- perception's mode and camera calibration (perception.launch's default config, as above) -->
    <arg name="mode" value="$(arg mode)"/>
    <arg name="camera_calibration" value="$(arg camera_calibration)"/>
  </include>

  <node if="$(arg gui)" pkg="rviz" type="rviz" name="rviz" args="-d $(find dualgrasp)/config/sim.rviz"/>
</launch>
