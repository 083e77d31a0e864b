"""Independent references the tests check hopperpin against: a Lagrangian derivation of
the dynamics, a spring-mass runner, and the helpers the twin tests share."""
