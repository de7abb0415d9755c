# Three Solos fly the figure-eight side by side, 6 m apart east to west, each learning its
# own path. The members differ as real aircraft do: B is heavier in inertia and draggier
# (a payload), C carries a softer roll and pitch tune. `solo-ilc fly --formation
# missions/formation-figure-eight.yaml` starts one bundled simulator per member, each
# booted under its slot; give a member `connect:` to fly a real vehicle instead.
mission: figure-eight.waypoints
min_separation_m: 4.0
vehicles:
  - name: A
    sysid: 1
    offset: {north: 0.0, east: -6.0}
  - name: B
    sysid: 2
    offset: {north: 0.0, east: 0.0}
    simulator:
      overrides:
        airframe: {inertia_mismatch: [0.85, 0.85, 0.9], drag: 0.32}
  - name: C
    sysid: 3
    offset: {north: 0.0, east: 6.0}
    simulator:
      overrides:
        params: {ATC_ANG_RLL_P: 7.5, ATC_ANG_PIT_P: 6.5}
