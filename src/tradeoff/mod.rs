//! Speed against accuracy (issue 8): the tradeoff table and the calibration of λ.
