//! Static linear periodic solver (paper §3.1) and analytical estimates (§4.1).
