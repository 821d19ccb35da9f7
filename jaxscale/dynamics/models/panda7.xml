<!--
  A Franka-Emika-Panda-like 7-DOF arm for benchmarks and examples (no meshes, no gripper
  joints; contacts off).

  Kinematics (link offsets and joint axes) and inertial parameters (mass, COM, full inertia
  of links 1-7, and the hand lumped as a fixed body on link 7) are the published Panda
  values (Franka Emika's model as used in MuJoCo Menagerie's franka_emika_panda, from the
  identification of Gaz et al., RA-L 2019). Joint limits are Franka's published interface
  limits, repeated in jaxscale._robot.PANDA_LIMITS:
    qdot   [2.175 2.175 2.175 2.175 2.61 2.61 2.61] rad/s
    qddot  [15 7.5 10 12.5 15 20 20] rad/s^2
    qdddot [7500 3750 5000 6250 7500 10000 10000] rad/s^3
    tau    [87 87 87 87 12 12 12] N m
    taudot [1000 x7] N m/s
  Friction is NOT identified here: damping 0.05 N m s/rad and frictionloss 0.2 N m are
  illustrative values (jaxscale applies frictionloss as V2 tanh(qdot/eps)). No rotor
  armature is modelled.
-->
<mujoco model="panda7">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" integrator="Euler">
    <flag contact="disable"/>
  </option>
  <default>
    <joint axis="0 0 1" damping="0.05" frictionloss="0.2" range="-2.8973 2.8973"/>
  </default>
  <worldbody>
    <body name="link0">
      <inertial mass="0.629769" pos="-0.041018 -0.00014 0.049974"
                fullinertia="0.00315 0.00388 0.004285 8.2904e-7 0.00015 8.2299e-6"/>
      <body name="link1" pos="0 0 0.333">
        <inertial mass="4.970684" pos="0.003875 0.002081 -0.04762"
                  fullinertia="0.70337 0.70661 0.0091170 -0.00013900 0.0067720 0.019169"/>
        <joint name="joint1"/>
        <body name="link2" quat="1 -1 0 0">
          <inertial mass="0.646926" pos="-0.003141 -0.02872 0.003495"
                    fullinertia="0.0079620 2.8110e-2 2.5995e-2 -3.925e-3 1.0254e-2 7.04e-4"/>
          <joint name="joint2" range="-1.7628 1.7628"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0">
            <inertial mass="3.228604" pos="2.7518e-2 3.9252e-2 -6.6502e-2"
                      fullinertia="3.7242e-2 3.6155e-2 1.083e-2 -4.761e-3 -1.1396e-2 -1.2805e-2"/>
            <joint name="joint3"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0">
              <inertial mass="3.587895" pos="-5.317e-2 1.04419e-1 2.7454e-2"
                        fullinertia="2.5853e-2 1.9552e-2 2.8323e-2 7.796e-3 -1.332e-3 8.641e-3"/>
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <inertial mass="1.225946" pos="-1.1953e-2 4.1065e-2 -3.8437e-2"
                          fullinertia="3.5549e-2 2.9474e-2 8.627e-3 -2.117e-3 -4.037e-3 2.29e-4"/>
                <joint name="joint5"/>
                <body name="link6" quat="1 1 0 0">
                  <inertial mass="1.666555" pos="6.0149e-2 -1.4117e-2 -1.0517e-2"
                            fullinertia="1.964e-3 4.354e-3 5.433e-3 1.09e-4 -1.158e-3 3.41e-4"/>
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0">
                    <inertial mass="0.735522" pos="1.0517e-2 -4.252e-3 6.1597e-2"
                              fullinertia="1.2516e-2 1.0027e-2 4.815e-3 -4.28e-4 -1.196e-3 -7.41e-4"/>
                    <joint name="joint7"/>
                    <body name="hand" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834">
                      <inertial mass="0.73" pos="-0.01 0 0.03" diaginertia="0.001 0.0025 0.0017"/>
                      <site name="tool" pos="0 0 0.1034"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="joint1"/><motor joint="joint2"/><motor joint="joint3"/><motor joint="joint4"/>
    <motor joint="joint5"/><motor joint="joint6"/><motor joint="joint7"/>
  </actuator>
</mujoco>
