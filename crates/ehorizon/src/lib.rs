//! Routes and the electronic horizon: distance-indexed road profiles, speed profiles, and the
//! ADASIS-v2-style message stream a car receives (provider) and rebuilds into the slope ahead
//! (reconstructor). Knows nothing of vehicles or optimisers.
