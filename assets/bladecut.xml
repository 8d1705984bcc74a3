<!--
BladeCut MuJoCo scene: a rigid blade on a two-axis mount (slide z = pressing, slide x = slicing)
above a tissue layer on bone, on a table.

THIS FILE IS A TEMPLATE. It is loaded by envs/blade_mujoco.py (BladeScene) through mujoco.MjSpec,
which overwrites, from the tissue model's configuration (the one source of truth):
  * mesh "blade_mesh"     : the blade cross-section of TissueConfig.blade (envs.tissue.blade
                            outline: wedge angle, edge radius, thickness / punch width, corner
                            radius), extruded along x over TissueConfig.length_x;
  * geoms "tissue", "bone": size and position from tissue_thickness, bone_thickness, width,
                            length_x, cut_y (the "bone" geom is the rigid base for
                            foundation="rigid");
  * body "mount_z" pos    : so that slide_z = 0 puts the blade edge on the tissue surface;
  * sites "edge", "ft"    : the blade's pose point (its edge) and the F/T sensor flange;
  * the blade holder box and the camera placement.
The placeholder sizes below ("PLACEHOLDER") are never used as physical values.

Frames (see docs/coupling.md): MuJoCo world z points UP, the project's depth z points DOWN into
the material. World = R (project) + offset with R = diag(1, -1, -1) (a proper rotation by pi
about x): world x = slicing x, world y = -(y - y_cut), world z = surface_height - depth. The table
top is world z = 0; bone occupies [0, bone_thickness], tissue [bone_thickness, surface_height].

Values owned by THIS file (the mount, not the cut): masses of the carriages and blade holder,
steel density of the blade, servo gains and force limits, the substep, the blade's visual height
(custom numeric "blade_height"), the holder size (custom numeric "holder_size"), the drives'
integral gains (custom numeric "servo_kp").
-->
<mujoco model="bladecut">
  <compiler angle="radian" autolimits="true"/>

  <!-- 1 ms substep; implicitfast integrates joint damping and actuator velocity gains implicitly,
       which the coupling uses to integrate the tissue/bone tangent stiffness implicitly
       (docs/coupling.md). Collision detection is off: the FE model does all blade-tissue-bone
       contact and no geom collides (contype = conaffinity = 0 below), so MuJoCo's collision
       pass would only find nothing. -->
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>

  <custom>
    <!-- visual height of the blade above its edge, m; holder box half-sizes (x, y, z), m -->
    <numeric name="blade_height" data="0.02"/>
    <numeric name="holder_size" data="0.012 0.004 0.006"/>
    <!-- integral action of the drives' velocity loops (z, x), N/m: force = kv (v_cmd - v)
         + kp (r - q), r the integrated command, |kp (r - q)| <= the force limit (anti-windup);
         kp / kv = 100 1/s (integral time 10 ms, one control period); run by the coupling's
         substep loop (envs/coupling_kernels.py), docs/coupling.md -->
    <numeric name="servo_kp" data="2.5e5 1.2e5"/>
  </custom>

  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
    <map znear="0.001" zfar="5"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.55 0.55 0.6" rgb2="0.45 0.45 0.5"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
    <material name="steel" rgba="0.78 0.8 0.84 1" specular="0.9" shininess="0.8"/>
    <material name="tissue" rgba="0.85 0.35 0.35 0.6"/>
    <material name="bone" rgba="0.93 0.9 0.8 1"/>
    <material name="mount" rgba="0.25 0.27 0.3 1"/>
    <!-- PLACEHOLDER vertices, replaced by BladeScene from TissueConfig.blade -->
    <mesh name="blade_mesh" vertex="0 0 0  1e-3 0 0  0 1e-3 0  0 0 1e-3"/>
  </asset>

  <default>
    <!-- the FE model does all blade-tissue-bone contact: no MuJoCo collisions at all -->
    <geom contype="0" conaffinity="0"/>
    <joint armature="0" damping="0" limited="false"/>
  </default>

  <worldbody>
    <light name="key" pos="0.1 -0.15 0.3" dir="-0.3 0.5 -1" diffuse="0.8 0.8 0.8"/>
    <light name="fill" pos="-0.1 0.1 0.2" dir="0.3 -0.3 -1" diffuse="0.3 0.3 0.3"/>

    <geom name="table" type="box" pos="0 0 -0.01" size="0.15 0.1 0.01" material="table"/>
    <!-- PLACEHOLDER sizes/positions, set by BladeScene from TissueConfig -->
    <geom name="bone" type="box" pos="0 0 0" size="1e-3 1e-3 1e-3" material="bone"/>
    <geom name="tissue" type="box" pos="0 0 0" size="1e-3 1e-3 1e-3" material="tissue"/>

    <!-- looks along the blade (world +x), so the cross-section is seen as in the FE model -->
    <camera name="section" mode="fixed" pos="-0.12 0 0.02" xyaxes="0 -1 0 0 0 1" fovy="20"/>
    <camera name="oblique" mode="fixed" pos="-0.09 -0.09 0.07" xyaxes="0.707 -0.707 0 0.35 0.35 0.87"
            fovy="30"/>

    <!-- pressing axis. pos (PLACEHOLDER) is set so that slide_z = 0 <=> edge on the surface -->
    <body name="mount_z" pos="0 0 0" gravcomp="1">
      <!-- armature: the drive's reflected rotor/ball-screw inertia (kg). It also bounds the
           explicit stability of a SATURATED servo (MuJoCo integrates a clamped actuator
           explicitly): kv h / m_eff < 1 must hold, see docs/coupling.md -->
      <joint name="slide_z" type="slide" axis="0 0 1" armature="2.0"/>
      <inertial pos="0 0 0.04" mass="0.5" diaginertia="2e-4 2e-4 1e-4"/>
      <geom name="mount_z_vis" type="box" pos="0 0 0.045" size="0.02 0.012 0.008" material="mount"/>

      <!-- slicing axis -->
      <body name="carriage_x" pos="0 0 0" gravcomp="1">
        <joint name="slide_x" type="slide" axis="1 0 0" armature="1.0"/>
        <inertial pos="0 0 0.033" mass="0.2" diaginertia="5e-5 5e-5 3e-5"/>
        <geom name="carriage_x_vis" type="box" pos="0 0 0.033" size="0.014 0.008 0.004"
              material="mount"/>

        <!-- the tool, welded to the flange of the x carriage through the 6-axis F/T sensor.
             Body origin = the blade's pose point (the lowest point of its edge). -->
        <body name="blade" pos="0 0 0" gravcomp="1">
          <site name="edge" pos="0 0 0" size="0.0005" rgba="1 0 0 1"/>
          <!-- PLACEHOLDER pos: the flange, top of the holder -->
          <site name="ft" pos="0 0 0.03" size="0.001" rgba="0 0 1 1"/>
          <geom name="blade" type="mesh" mesh="blade_mesh" material="steel" density="7850"/>
          <!-- PLACEHOLDER pos/size, from custom "holder_size" and "blade_height" -->
          <geom name="holder" type="box" pos="0 0 0.026" size="0.012 0.004 0.006" mass="0.08"
                material="mount"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Velocity servos with force limits: the action of BladeCut-v0 is a commanded blade
         velocity, and a saturating force is what protects the bone in a real drive.
         force = kv (ctrl - qdot), clamped to forcerange; the coupling writes
         ctrl = v_cmd + (kp / kv) (r - q) every substep (integral action, "servo_kp" above). kv is integrated implicitly while the
         force is within its range, explicitly when clamped; kv h / m_eff = 0.89 (z), 0.93 (x)
         < 1 keeps the clamped servo free of bang-bang chatter (docs/coupling.md). -->
    <velocity name="v_z" joint="slide_z" kv="2500" forcerange="-100 100" ctrlrange="-0.05 0.05"/>
    <velocity name="v_x" joint="slide_x" kv="1200" forcerange="-50 50" ctrlrange="-0.1 0.1"/>
  </actuator>

  <sensor>
    <!-- 6-axis F/T sensor between the blade (child) and the x carriage (parent) -->
    <force name="ft_force" site="ft"/>
    <torque name="ft_torque" site="ft"/>
    <jointpos name="q_z" joint="slide_z"/>
    <jointpos name="q_x" joint="slide_x"/>
    <jointvel name="qd_z" joint="slide_z"/>
    <jointvel name="qd_x" joint="slide_x"/>
  </sensor>
</mujoco>
