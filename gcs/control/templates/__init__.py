"""Copyable, working examples of the control core's two plug-in points
(`gcs.control.protocols`): a trajectory kind (`trajectory_template.Ellipse`) and a formation
law kind (`law_template.SlotTracking`). Copy a file into your own package, rename the class,
and name it in a mission by dotted path; docs/custom_law.md walks through it."""
