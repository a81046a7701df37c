"""What several test modules share: the `formation` command and its flights
(tests.helpers.flight), simulator processes (simproc), a headless browser and the live view's
watched flight, a signing attacker process, and small checks used by more than one module.
No test lives here."""
