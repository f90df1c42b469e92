"""The train-slab track-bridge interaction (TSTBI) model: plain numpy/scipy/numba, no ROS.

Beam elements and the structure (rail, slab, girder, piers; ``beam``, ``structure``), its
modes (``modes``, ``modal``), the vehicles and consist (``vehicle``, ``train``), wheel-rail
contact (``contact``: laws, numpy reference and compiled kernel), compiled kernels
(``kernels``), track irregularities (``irregularity``),
support motion (``seismic``), the coupled simulation and its compiled step (``simulation``,
``stepper``), the streaming engine on live ground motion (``engine``), the crossing setup
(``crossing``), closed forms for tests (``fryba``, ``newmark``) and ``tstbi simulate``
(``run``).
"""
