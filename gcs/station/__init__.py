"""The station's tick: telemetry intake, the lockstep clock, bring-up, the control pass, the
mode and arming watch, deadlines; `Station` keeps the sequence."""
