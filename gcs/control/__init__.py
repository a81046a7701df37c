"""The paper's control core: trajectories m(t), the formation graph, laws (17)/(23), the
mapping (6)/exact, the fleet pass and its per-agent reference twins, integral term, stability."""
