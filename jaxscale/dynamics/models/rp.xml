<!--
  The paper's RP manipulator (§V, Table I), horizontal plane.

  Frame convention (the paper's DH frames are not printed; this is the reading adopted):
  - world z is vertical; gravity along -z loads neither joint.
  - joint 1 (theta1): hinge about the vertical z axis at the origin.
  - joint 2 (d2): slide along the arm, the x axis of link 1; d2 is the tool's distance
    from the vertical axis (the tool point is the origin of link 2's frame).
  - link 1: mass 23.90 kg, COG 0.10 m above the axis (perpendicular to the plane of motion,
    so it does not enter the planar dynamics); Table I's (Ixx, Iyy, Izz) = (2.521, 1.671,
    1.358) are taken in a DH frame whose y axis is vertical, so the inertia about the
    vertical axis is Iyy = 1.671 kg m^2 (MJCF diaginertia = Ixx, Izz, Iyy).
  - link 2: mass 3.88 kg, COG 0.30 m behind the tool along the arm (DH z2 along the arm);
    Table I's (0.336, 0.336, 0.026) gives 0.026 about the arm axis and 0.336 about the
    vertical axis (MJCF diaginertia = 0.026, 0.336, 0.336).
  Friction v = V1 qdot + V2 sign(qdot): V1 is the joint damping below; V2 = 2 (N m, N) is
  the frictionloss, which jaxscale applies as the smooth term V2 tanh(qdot/eps) (see
  jaxscale._robot) rather than through MuJoCo's constraint solver.
  Closed form (test oracle), r = d2 - 0.30, I = 1.671 + 0.336:
    tau1 = (I + m2 r^2) theta1'' + 2 m2 r d2' theta1' + V1_1 theta1' + V2 tanh(theta1'/eps)
    tau2 = m2 d2'' - m2 r theta1'^2 + V1_2 d2' + V2 tanh(d2'/eps)
-->
<mujoco model="rp_manipulator">
  <option timestep="0.0002" gravity="0 0 -9.81" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="link1" pos="0 0 0">
      <joint name="theta1" type="hinge" axis="0 0 1" damping="1.5e-3" frictionloss="2"/>
      <inertial pos="0 0 0.10" mass="23.90" diaginertia="2.521 1.358 1.671"/>
      <body name="link2" pos="0 0 0">
        <joint name="d2" type="slide" axis="1 0 0" damping="2.8e-3" frictionloss="2"/>
        <inertial pos="-0.30 0 0" mass="3.88" diaginertia="0.026 0.336 0.336"/>
        <site name="tool" pos="0 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau1" joint="theta1"/>
    <motor name="tau2" joint="d2"/>
  </actuator>
</mujoco>
