"""The station's tick, one concern per module: telemetry intake, the lockstep clock and the
real-time deadlines, bring-up, the control pass, sending, the mode and arming watch, the loss
and keep-out guard, the tick observers, the end; `Station` keeps the sequence."""
