# Scenario 2 of the paper (§IV-B), reconstructed from its text and the description of
# its Fig. 5. The paper publishes no timings; every choice below says where it comes from.
#
#   "A robot ... is placed in a room with two persons talking together. Then, a faulty
#    wiring ignites some papers. One of the two persons yells, and then comes a third
#    person in the room."  (§IV-B)
#
# Fig. 5, as the text describes it: o1 is the person who yells, o3 the fire, o4 the third
# person, detected near n = 1200; focus on o1 from n = 300 to 600; from n = 1500 to 1900
# o1 (yelling) is the object to be targeted while o3 still crackles; about 2000 frames.
# Frames are 20 ms (T_w of §IV-A), so 2000 frames = 40 s.
name: fire
description: >
  Two persons talk together, papers catch fire and crackle, one person yells, a third
  person comes in (Cohen-Lhyver et al. 2015, Scenario 2).
frame_s: 0.02
n_frames: 2000          # "about 2000 frames" (Fig. 5)
field_of_view_deg: 60   # full width; the authors' later code tests |θ| <= 30°
head:
  rest_azimuth_deg: 0   # the robot faces +x at rest; nothing is in view there
  max_speed_deg_s: null # instant turns, as in the paper's label-level simulator
modalities:             # Eq. (12); the empty label ∅ ("none") is implicit
  - name: audio
    labels: [talking, crackling, yelling]
  - name: visual
    labels: [person, fire]
    needs_view: true    # a visual label only while the object is in the field of view
error_rates:            # ε(a) = ε(v) = 40 % (§IV-B); `dwmod reproduce --error-rate` overrides
  audio: 0.4
  visual: 0.4
# The physical scene of the co-simulation (sim/scene.py); the label-level runs ignore it.
world:
  room_size_m: [10.0, 10.0]   # a 10 m x 10 m room around the robot
  camera: {width_px: 160, height_px: 120, every_n_frames: 1}
objects:
  # The two persons talk together, so they stand side by side: 20° apart, both inside the
  # 60° view when the robot faces either one, and both outside it at rest.
  - id: 1
    name: person who yells
    azimuth_deg: 50
    # Fig. 5: the robot is focused on o1 from n = 300; o1 is the first thing it hears.
    present: [300, 2000]
    labels:
      audio:
        - [300, 1500, talking]
        - [1500, 1900, yelling]   # Fig. 5: o1 yells from n = 1500 to 1900
        - [1900, 2000, talking]
      visual:
        - [300, 2000, person]
    body:                       # standing 2 m away, facing the robot
      kind: person
      distance_m: 2.0
      appearance: {rgb: "#2f6fd0"}   # blue shirt
  - id: 2
    name: second person
    azimuth_deg: 70
    # Fig. 5: the focus on o1 ends near n = 600, when the conversation becomes two-sided:
    # the second person starts answering, and talking persons are then the norm.
    present: [600, 2000]
    labels:
      audio:
        - [600, 2000, talking]
      visual:
        - [600, 2000, person]
    body:                       # beside o1, 0.7 m from it
      kind: person
      distance_m: 2.0
      appearance: {rgb: "#2e9e5b"}   # green shirt
  - id: 3
    name: fire
    # The papers are away from the persons, behind the robot on its right.
    azimuth_deg: -100
    # "Then, a faulty wiring ignites some papers": after the conversation has started
    # (n = 600) and before the third person comes in (n = 1200); midway, n = 900.
    present: [900, 2000]
    labels:
      audio:
        - [900, 2000, crackling]
      visual:
        - [900, 2000, fire]
    body:                       # burning papers on the floor
      kind: fire
      distance_m: 2.0
      height_m: 0.8
      radius_m: 0.3
  - id: 4
    name: third person
    # Joins the two others: inside the view when the robot faces o1, outside it at rest.
    azimuth_deg: 35
    # Fig. 5: o4 is detected near n = 1200; a person talking, congruent.
    present: [1200, 2000]
    labels:
      audio:
        - [1200, 2000, talking]
      visual:
        - [1200, 2000, person]
    body:                       # walks in from the far corner and joins the two others;
      kind: person                # azimuth_deg above is where it stops (at 27.2 s), on its
      x_m: 4.5                    # way the world's ground truth gives its true azimuth
      y_m: -1.5
      appearance: {rgb: "#8e44ad"}   # purple shirt
      motion:
        speed_m_s: 1.2            # walking pace; starts at its first frame, n = 1200
        waypoints:
          - {x_m: 3.0, y_m: 0.2}
          - {azimuth_deg: 35, distance_m: 2.4}
# The ideal attention schedule: which object the robot should face, frame by frame
# (the paper's blue dashed line). Under the model's default reading (Eq. 10: the head
# holds its last order when nothing is incongruent):
ideal:
  # o1 is the first object heard in a new environment: no other object shares its
  # category, so it is incongruent; the head then holds on o1 when o2 joins at n = 600.
  - [300, 900, 1]
  # The fire is the unexpected event (§IV-B: "on which the robot must focus").
  - [900, 1500, 3]
  # Fig. 5: from n = 1500 to 1900 o1, yelling, is the object to be targeted.
  - [1500, 1900, 1]
  # o1 talks again; the fire is still the only crackling object: back to it.
  - [1900, 2000, 3]
