"""Test support shared by the tests and the benchmarks (imported on its own, not by
``import jaxscale``): the randomised property suite's cases and their re-checks outside
jaxscale (:mod:`jaxscale.testing.cases`), the torque limits under MuJoCo's own friction loss
(:mod:`jaxscale.testing.friction`), a speed reduction at a random period
(:mod:`jaxscale.testing.online`), faults in the closed loop (:mod:`jaxscale.testing.faults`),
the comparison with TOPP-RA (:mod:`jaxscale.testing.peers`, needs the ``peers`` extra), and
benchmark results written with their manifest (:mod:`jaxscale.testing.results`)."""
