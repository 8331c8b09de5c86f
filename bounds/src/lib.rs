//! `rled-bounds`: the constants ζ, ξ and λmax the laws need, computed from the model (issue 3).
