//! The stability matrix (issue 8): Table I parameters at their extremes and time steps around the stability limit.
