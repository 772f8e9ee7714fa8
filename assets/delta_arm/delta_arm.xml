<mujoco model="delta_arm">
  <compiler angle="radian" meshdir="meshes"/>

  <option integrator="implicitfast"/>

  <size nkey="1"/>

  <asset>
    <material name="steel" rgba="0.55 0.57 0.6 1"/>
    <material name="chassis_paint" rgba="0.85 0.45 0.1 1"/>
    <material name="rubber" rgba="0.08 0.08 0.08 1"/>
    <material name="carbon" rgba="0.15 0.15 0.17 1"/>
    <material name="aluminium" rgba="0.78 0.79 0.8 1"/>
    <material name="nozzle" rgba="0.2 0.45 0.85 1"/>
    <material name="ground" rgba="0.45 0.36 0.25 1"/>
    <mesh name="base_plate" content_type="model/stl" file="base_plate.stl"/>
    <mesh name="platform_plate" content_type="model/stl" file="platform_plate.stl"/>
    <mesh name="nozzle" content_type="model/stl" file="nozzle.stl"/>
  </asset>

  <worldbody>
    <body name="chassis">
      <joint name="chassis_x" type="slide" axis="1 0 0"/>
      <geom size="0.7 0.54 0.05" pos="0 0 1.36" type="box" contype="0" conaffinity="0" group="3" mass="260"/>
      <geom size="0.04 0.04 0.57" pos="-0.76 -0.3 0.79" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <geom size="0.22 0.06" pos="-0.76 -0.3 0.22" quat="0.707107 0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="1" density="0" material="rubber"/>
      <geom size="0.04 0.04 0.57" pos="-0.76 0.3 0.79" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <geom size="0.22 0.06" pos="-0.76 0.3 0.22" quat="0.707107 0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="1" density="0" material="rubber"/>
      <geom size="0.04 0.04 0.57" pos="0.76 -0.3 0.79" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <geom size="0.22 0.06" pos="0.76 -0.3 0.22" quat="0.707107 0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="1" density="0" material="rubber"/>
      <geom size="0.04 0.04 0.57" pos="0.76 0.3 0.79" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <geom size="0.22 0.06" pos="0.76 0.3 0.22" quat="0.707107 0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="1" density="0" material="rubber"/>
      <geom size="0.8 0.04 0.04" pos="0 -0.6 1.36" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <geom size="0.8 0.04 0.04" pos="0 0.6 1.36" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <geom size="0.04 0.64 0.04" pos="-0.76 0 1.36" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <geom size="0.04 0.64 0.04" pos="-0.62 0 1.36" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <geom size="0.04 0.64 0.04" pos="0.62 0 1.36" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <geom size="0.04 0.64 0.04" pos="0.76 0 1.36" type="box" contype="0" conaffinity="0" group="1" density="0" material="chassis_paint"/>
      <body name="arm_base" pos="0 0 1.35">
        <geom quat="1 0 0 0" type="mesh" contype="0" conaffinity="0" group="1" density="0" material="aluminium" mesh="base_plate"/>
        <geom size="0.045 0.05" pos="0.2 -0.07 0" quat="0.707107 -0.707107 0 0" type="cylinder" contype="0" conaffinity="0" group="1" density="0" material="steel"/>
        <geom size="0.045 0.05" pos="-0.0393782 0.208205 0" quat="0.707107 0.353553 -0.612372 0" type="cylinder" contype="0" conaffinity="0" group="1" density="0" material="steel"/>
        <geom size="0.045 0.05" pos="-0.160622 -0.138205 0" quat="0.707107 0.353553 0.612372 0" type="cylinder" contype="0" conaffinity="0" group="1" density="0" material="steel"/>
        <body name="upper_arm_0" pos="0.2 0 0" quat="0.99649 0 -0.0837172 0">
          <joint name="shoulder_0" range="-1.13446 1.48353" actuatorfrcrange="-84.74 84.74" ref="-0.167631" armature="0.03144" damping="0.13" frictionloss="2" axis="0 1 0"/>
          <geom size="0.018 0.175" pos="0.175 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="2" mass="0.44" material="carbon"/>
          <geom size="0.012 0.04" pos="0.35 0 0" quat="0.707107 0.707107 0 0" type="capsule" contype="0" conaffinity="2" mass="0.11" material="aluminium"/>
          <body name="rod_0_0" pos="0.35 -0.04 0" quat="0.405445 0 -0.91412 0">
            <joint name="rod_0_0_ball" type="ball" damping="0.0001"/>
            <geom size="0.007 0.4" pos="0 0 0.4" quat="0 1 0 0" type="capsule" contype="0" conaffinity="2" mass="0.06" material="carbon"/>
            <site name="rod_0_0_tip" pos="0 0 0.8"/>
          </body>
          <body name="rod_0_1" pos="0.35 0.04 0" quat="0.405445 0 -0.91412 0">
            <joint name="rod_0_1_ball" type="ball" damping="0.0001"/>
            <geom size="0.007 0.4" pos="0 0 0.4" quat="0 1 0 0" type="capsule" contype="0" conaffinity="2" mass="0.06" material="carbon"/>
            <site name="rod_0_1_tip" pos="0 0 0.8"/>
          </body>
        </body>
        <body name="upper_arm_1" pos="-0.1 0.173205 0" quat="0.498245 0.0725012 -0.0418586 0.862985">
          <joint name="shoulder_1" range="-1.13446 1.48353" actuatorfrcrange="-84.74 84.74" ref="-0.167631" armature="0.03144" damping="0.13" frictionloss="2" axis="0 1 0"/>
          <geom size="0.018 0.175" pos="0.175 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="2" mass="0.44" material="carbon"/>
          <geom size="0.012 0.04" pos="0.35 0 0" quat="0.707107 0.707107 0 0" type="capsule" contype="0" conaffinity="2" mass="0.11" material="aluminium"/>
          <body name="rod_1_0" pos="0.35 -0.04 0" quat="0.405445 0 -0.91412 0">
            <joint name="rod_1_0_ball" type="ball" damping="0.0001"/>
            <geom size="0.007 0.4" pos="0 0 0.4" quat="0 1 0 0" type="capsule" contype="0" conaffinity="2" mass="0.06" material="carbon"/>
            <site name="rod_1_0_tip" pos="0 0 0.8"/>
          </body>
          <body name="rod_1_1" pos="0.35 0.04 0" quat="0.405445 0 -0.91412 0">
            <joint name="rod_1_1_ball" type="ball" damping="0.0001"/>
            <geom size="0.007 0.4" pos="0 0 0.4" quat="0 1 0 0" type="capsule" contype="0" conaffinity="2" mass="0.06" material="carbon"/>
            <site name="rod_1_1_tip" pos="0 0 0.8"/>
          </body>
        </body>
        <body name="upper_arm_2" pos="-0.1 -0.173205 0" quat="-0.498245 0.0725012 0.0418586 0.862985">
          <joint name="shoulder_2" range="-1.13446 1.48353" actuatorfrcrange="-84.74 84.74" ref="-0.167631" armature="0.03144" damping="0.13" frictionloss="2" axis="0 1 0"/>
          <geom size="0.018 0.175" pos="0.175 0 0" quat="0.707107 0 -0.707107 0" type="capsule" contype="0" conaffinity="2" mass="0.44" material="carbon"/>
          <geom size="0.012 0.04" pos="0.35 0 0" quat="0.707107 0.707107 0 0" type="capsule" contype="0" conaffinity="2" mass="0.11" material="aluminium"/>
          <body name="rod_2_0" pos="0.35 -0.04 0" quat="0.405445 0 -0.91412 0">
            <joint name="rod_2_0_ball" type="ball" damping="0.0001"/>
            <geom size="0.007 0.4" pos="0 0 0.4" quat="0 1 0 0" type="capsule" contype="0" conaffinity="2" mass="0.06" material="carbon"/>
            <site name="rod_2_0_tip" pos="0 0 0.8"/>
          </body>
          <body name="rod_2_1" pos="0.35 0.04 0" quat="0.405445 0 -0.91412 0">
            <joint name="rod_2_1_ball" type="ball" damping="0.0001"/>
            <geom size="0.007 0.4" pos="0 0 0.4" quat="0 1 0 0" type="capsule" contype="0" conaffinity="2" mass="0.06" material="carbon"/>
            <site name="rod_2_1_tip" pos="0 0 0.8"/>
          </body>
        </body>
      </body>
    </body>
    <body name="platform" pos="0 0 0.78">
      <joint name="platform_free" type="free"/>
      <geom quat="1 0 0 0" type="mesh" contype="0" conaffinity="2" mass="0.35" material="aluminium" mesh="platform_plate"/>
      <geom type="mesh" contype="0" conaffinity="2" mass="0.15" material="nozzle" mesh="nozzle"/>
      <site name="tcp" size="0.004" pos="0 0 -0.05" rgba="1 0.1 0.1 1"/>
      <site name="platform_0_0" pos="0.05 -0.04 0"/>
      <site name="platform_0_1" pos="0.05 0.04 0"/>
      <site name="platform_1_0" pos="0.00964102 0.0633013 0"/>
      <site name="platform_1_1" pos="-0.059641 0.0233013 0"/>
      <site name="platform_2_0" pos="-0.059641 -0.0233013 0"/>
      <site name="platform_2_1" pos="0.00964102 -0.0633013 0"/>
    </body>
  </worldbody>

  <equality>
    <connect name="loop_0_0" site1="rod_0_0_tip" site2="platform_0_0" solref="0.005" solimp="0.99 0.999 0.0001"/>
    <connect name="loop_0_1" site1="rod_0_1_tip" site2="platform_0_1" solref="0.005" solimp="0.99 0.999 0.0001"/>
    <connect name="loop_1_0" site1="rod_1_0_tip" site2="platform_1_0" solref="0.005" solimp="0.99 0.999 0.0001"/>
    <connect name="loop_1_1" site1="rod_1_1_tip" site2="platform_1_1" solref="0.005" solimp="0.99 0.999 0.0001"/>
    <connect name="loop_2_0" site1="rod_2_0_tip" site2="platform_2_0" solref="0.005" solimp="0.99 0.999 0.0001"/>
    <connect name="loop_2_1" site1="rod_2_1_tip" site2="platform_2_1" solref="0.005" solimp="0.99 0.999 0.0001"/>
  </equality>

  <actuator>
    <general name="shoulder_0_position" joint="shoulder_0" ctrlrange="-1.43446 1.78353" forcerange="-84.74 84.74" input="pos" biastype="affine" gainprm="4000" biasprm="0 -4000 -77.3013"/>
    <general name="shoulder_0_velocity" joint="shoulder_0" ctrlrange="-15 15" input="vel" biastype="affine" gainprm="2.69873" biasprm="0 0 -2.69873"/>
    <general name="shoulder_1_position" joint="shoulder_1" ctrlrange="-1.43446 1.78353" forcerange="-84.74 84.74" input="pos" biastype="affine" gainprm="4000" biasprm="0 -4000 -77.3013"/>
    <general name="shoulder_1_velocity" joint="shoulder_1" ctrlrange="-15 15" input="vel" biastype="affine" gainprm="2.69873" biasprm="0 0 -2.69873"/>
    <general name="shoulder_2_position" joint="shoulder_2" ctrlrange="-1.43446 1.78353" forcerange="-84.74 84.74" input="pos" biastype="affine" gainprm="4000" biasprm="0 -4000 -77.3013"/>
    <general name="shoulder_2_velocity" joint="shoulder_2" ctrlrange="-15 15" input="vel" biastype="affine" gainprm="2.69873" biasprm="0 0 -2.69873"/>
    <general name="chassis_drive" joint="chassis_x" ctrlrange="-1000 1000" forcerange="-4000 4000" input="pos" biastype="affine" gainprm="200000" biasprm="0 -200000 -40000"/>
  </actuator>

  <sensor>
    <framepos objtype="site" objname="tcp" reftype="xbody" refname="arm_base" name="tcp_pos"/>
    <framequat objtype="xbody" objname="platform" name="platform_quat"/>
    <jointpos joint="shoulder_0" name="shoulder_0_pos"/>
    <jointpos joint="shoulder_1" name="shoulder_1_pos"/>
    <jointpos joint="shoulder_2" name="shoulder_2_pos"/>
    <jointvel joint="shoulder_0" name="shoulder_0_vel"/>
    <jointactuatorfrc joint="shoulder_0" name="shoulder_0_torque"/>

    <actuatorfrc actuator="shoulder_0_position" name="shoulder_0_position_force"/>

    <actuatorfrc actuator="shoulder_0_velocity" name="shoulder_0_velocity_force"/>
    <jointvel joint="shoulder_1" name="shoulder_1_vel"/>
    <jointactuatorfrc joint="shoulder_1" name="shoulder_1_torque"/>

    <actuatorfrc actuator="shoulder_1_position" name="shoulder_1_position_force"/>

    <actuatorfrc actuator="shoulder_1_velocity" name="shoulder_1_velocity_force"/>
    <jointvel joint="shoulder_2" name="shoulder_2_vel"/>
    <jointactuatorfrc joint="shoulder_2" name="shoulder_2_torque"/>

    <actuatorfrc actuator="shoulder_2_position" name="shoulder_2_position_force"/>

    <actuatorfrc actuator="shoulder_2_velocity" name="shoulder_2_velocity_force"/>
    <framepos objtype="site" objname="rod_0_0_tip" reftype="site" refname="platform_0_0" name="loop_gap_0_0"/>
    <framepos objtype="site" objname="rod_0_1_tip" reftype="site" refname="platform_0_1" name="loop_gap_0_1"/>
    <framepos objtype="site" objname="rod_1_0_tip" reftype="site" refname="platform_1_0" name="loop_gap_1_0"/>
    <framepos objtype="site" objname="rod_1_1_tip" reftype="site" refname="platform_1_1" name="loop_gap_1_1"/>
    <framepos objtype="site" objname="rod_2_0_tip" reftype="site" refname="platform_2_0" name="loop_gap_2_0"/>
    <framepos objtype="site" objname="rod_2_1_tip" reftype="site" refname="platform_2_1" name="loop_gap_2_1"/>
  </sensor>

  <keyframe>
    <key name="home" ctrl="-0.167631 0 -0.167631 0 -0.167631 0 0"/>
  </keyframe>
</mujoco>
