"""Impaired-aircraft testbed: vortex-lattice aerodynamics, the differential VLM, EKF damage
estimation, and a JSBSim six-DOF host.

Data flow (one module per concept): geometry → lattice → biot_savart/vlm → dvlm → dynamics
→ sensors → filters → logs. SI units and radians inside; the geometry frame is x aft, y
right, z up; reported loads are in body axes (x forward, y right, z down).
"""

__version__ = "0.1.0"
