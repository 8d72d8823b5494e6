"""Measuring the pipeline: the paper's experiments as scenarios, a Kinect noise model, metrics, real ground truth.

One job per module: ``operator`` (synthetic skeleton from angles), ``scenarios`` (Fig. 5, Fig. 6),
``noise`` (Kinect v1 model), ``metrics`` (every number, docs/metrics.md), ``groundtruth`` (KERAAL, DHP19,
recordings without truth), ``runner`` (filter x scenario -> metrics), ``calibrate`` (paper noise and LKF),
``smoothing`` (the joint stage for evaluation), ``results`` (what the evaluations return, and its JSON),
``tables`` (plain-text tables), ``report`` (HTML + figures).
The ``telearm eval`` and ``telearm report`` commands are in ``telearm.cli.evaluate``.
"""
