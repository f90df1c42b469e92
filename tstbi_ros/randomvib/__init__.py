"""Random vibration of the train - slab track - bridge system by the pseudo-excitation method
(Zeng et al. 2015): the linearised model (:mod:`.linear_contact`, :mod:`.linear_model`), the
random excitations as sums of harmonics (:mod:`.excitation`), the time-dependent spectra and
first-passage reliabilities (:mod:`.pem`), the Monte Carlo check on the same linear model
(:mod:`.montecarlo`) and the parameter sweeps (:mod:`.sweep`). No ROS in here."""
