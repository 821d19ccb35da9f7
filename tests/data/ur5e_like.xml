<mujoco model="ur5e_like">
  <!--
  A UR5e-like arm written for the tests from Universal Robots' published data: the DH
  parameters (d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996 m;
  alpha pi/2, 0, 0, pi/2, -pi/2, 0), the link masses (3.761, 8.058, 2.846, 1.37, 1.3,
  0.365 kg) and centres of mass in the DH frames, joint ranges of +-2 pi, the joint
  speed limit of 180 deg/s and the torque limits of the sizes (150 N m base, shoulder,
  elbow; 28 N m wrists). The inertia tensors are not published: each link is a solid
  cylinder of its mass along its longer extent (illustrative). No friction, no damping.
  Each body holds link i; its child body is placed by link i's DH transform Tz(d) Tx(a) Rx(alpha).
  -->
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="link1">
      <joint name="shoulder_pan" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
      <inertial pos="0.00000 -0.00193 0.13689" mass="3.761" diaginertia="0.011661 0.011661 0.006770"/>
      <body name="link2" pos="0.0000 0 0.1625" euler="1.5707963267948966 0 0">
        <joint name="shoulder_lift" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
        <inertial pos="-0.21250 0.00000 0.11336" mass="8.058" diaginertia="0.011749 0.127164 0.127164"/>
        <body name="link3" pos="-0.4250 0 0.0000">
          <joint name="elbow" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
          <inertial pos="-0.24220 0.00000 0.02650" mass="2.846" diaginertia="0.002277 0.037620 0.037620"/>
          <body name="link4" pos="-0.3922 0 0.0000">
            <joint name="wrist_1" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
            <inertial pos="0.00000 -0.01634 0.13150" mass="1.37" diaginertia="0.002448 0.002448 0.000839"/>
            <body name="link5" pos="0.0000 0 0.1333" euler="1.5707963267948966 0 0">
              <joint name="wrist_2" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
              <inertial pos="0.00000 0.01634 0.09790" mass="1.3" diaginertia="0.001481 0.001481 0.000796"/>
              <body name="link6" pos="0.0000 0 0.0997" euler="-1.5707963267948966 0 0">
                <joint name="wrist_3" type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586"/>
                <inertial pos="0.00000 0.00000 0.09844" mass="0.365" diaginertia="0.000386 0.000386 0.000164"/>
                <site name="tool" pos="0.0000 0 0.0996"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="shoulder_pan" forcerange="-150 150" forcelimited="true"/>
    <motor joint="shoulder_lift" forcerange="-150 150" forcelimited="true"/>
    <motor joint="elbow" forcerange="-150 150" forcelimited="true"/>
    <motor joint="wrist_1" forcerange="-28 28" forcelimited="true"/>
    <motor joint="wrist_2" forcerange="-28 28" forcelimited="true"/>
    <motor joint="wrist_3" forcerange="-28 28" forcelimited="true"/>
  </actuator>
</mujoco>
