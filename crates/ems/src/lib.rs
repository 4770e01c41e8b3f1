//! Energy-management controllers and the closed loop that joins the vehicle model (`hev-model`),
//! the electronic horizon (`ehorizon`) and the optimisers (`abc-opt`).
