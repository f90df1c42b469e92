"""Recorded earthquakes as regression tests: a bag made for replay carries its inputs (the
seismograph stream, the alerts), its run (station layout, node parameters) and the outputs
the pipeline gave; ``tstbi replay BAG --check`` runs the nodes again in lockstep
(:mod:`tstbi_ros.ros.lockstep`) and compares."""
