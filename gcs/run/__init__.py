"""`fly`: a mission in, a run record and a result out (the Python API stands here), with the
mission's radio."""
