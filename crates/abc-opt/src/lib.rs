//! Trajectory optimisers for sequential decision problems whose control lives on a lattice with a
//! slew limit: artificial bee colony (thesis and improved), exhaustive search and dynamic
//! programming. Knows nothing of vehicles: the problem comes in through a trait.
