"""Robots and plants by name, URDFs read, checked and generated, one adapter per engine.

* :mod:`~qtoolkit.robots.urdf_io`: safe reading and the checks every URDF goes through;
  :mod:`~qtoolkit.robots.urdf_gen`: the one generator of the bundled URDFs;
* :mod:`~qtoolkit.robots.pinocchio_adapter` and :mod:`~qtoolkit.robots.drake_adapter`: the one
  adapter to each engine (the MultibodyPlant loader included);
* :mod:`~qtoolkit.robots.identification` and :mod:`~qtoolkit.robots.pinocchio_acrobot`: a URDF
  acrobot in the paper's coordinates, its parameters and model class;
  :mod:`~qtoolkit.robots.rigid_body_fields`: ẋ = f + g u of any two-joint URDF, with Taylor jets;
* :mod:`~qtoolkit.robots.registry`: every robot, plant and bundled URDF by name.
"""

__all__: list[str] = []
