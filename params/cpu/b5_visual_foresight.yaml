# cpu preset: Table 3's planner and MBOLD's video model, read from the a2 record.
