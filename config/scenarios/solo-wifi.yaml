# A Solo's ground link: UDP through the controller's Wi-Fi. In order, late by 5-40 ms that
# wanders every 0.2 s, a stall now and then (2 % of slots: every frame held for 30 ms, then
# together), 1 % loss; both directions. Beside link-faults.yaml's independent per-frame
# delay (frames overtake there).
description: Solo Wi-Fi link, in order, 5-40 ms varying latency with stalls, 1 % loss
faults:
  drop_pct: 1.0
  latency:
    min_ms: 5.0
    max_ms: 40.0
    change_s: 0.2
    burst_pct: 2.0
    burst_ms: 30.0
