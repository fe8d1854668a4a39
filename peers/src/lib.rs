//! Peer-solver benchmarks live in `benches/peers.rs`: `cargo bench -p filippov-peers`.
