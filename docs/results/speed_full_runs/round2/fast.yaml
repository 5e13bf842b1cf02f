physics_dt_s: 0.02
