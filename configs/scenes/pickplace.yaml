# Pick and place by ear (paper section 4.4): cups and a ball a person may pick, and placement
# surfaces of known material (a ceramic plate, a steel tray, a wooden board). The robot explores all
# of them; `caver imitate placement` then infers which object was put down from the sound alone.
name: pickplace
description: pickable cups and a ball, and a plate, a tray and a board to put them on
budget_per_scene: 40

objects:
  wooden-cup:
    category: cup
    movable: true
    parts:
      - &cup {name: cup, shape: cylinder, size: [0.035, 0.08], offset: [0, 0, 0.04], material: wood,
              appearance: {texture: wood, color: [0.7, 0.5, 0.3]}, acoustic: {model: shell, thickness: 0.005}}
  ceramic-cup:
    category: cup
    movable: true
    parts:
      - {<<: *cup, material: ceramic, appearance: {texture: glazed, color: [0.92, 0.92, 0.9]},
         acoustic: {model: shell, thickness: 0.004}}
  plastic-cup:
    category: cup
    movable: true
    parts:
      - {<<: *cup, material: plastic, appearance: {texture: glossy, color: [0.2, 0.6, 0.9]},
         acoustic: {model: shell, thickness: 0.0015}}
  glass-cup:
    category: cup
    movable: true
    parts:
      - {<<: *cup, material: glass, appearance: {texture: glass, color: [0.85, 0.92, 0.92]},
         acoustic: {model: shell, thickness: 0.003}}
  metal-cup:
    category: cup
    movable: true
    parts:
      - {<<: *cup, material: steel, appearance: {texture: brushed-metal, color: [0.78, 0.78, 0.8]},
         acoustic: {model: shell, thickness: 0.0008}}
  rubber-ball:
    category: ball
    movable: true
    parts:
      - {name: ball, shape: sphere, size: [0.035], offset: [0, 0, 0.035], material: rubber,
         appearance: {texture: matte, color: [0.9, 0.3, 0.2]}, acoustic: {model: block}}
  plate:
    category: surface
    parts:
      - {name: plate, shape: cylinder, size: [0.11, 0.015], offset: [0, 0, 0.0075], material: ceramic,
         appearance: {texture: glazed, color: [0.95, 0.95, 0.97]}, acoustic: {model: plate, thickness: 0.006}}
  tray:
    category: surface
    parts:
      - {name: tray, shape: box, size: [0.24, 0.16, 0.012], offset: [0, 0, 0.006], material: steel,
         appearance: {texture: brushed-metal, color: [0.7, 0.7, 0.72]}, acoustic: {model: plate, thickness: 0.001}}
  board:
    category: surface
    parts:
      - {name: board, shape: box, size: [0.24, 0.16, 0.02], offset: [0, 0, 0.01], material: wood,
         appearance: {texture: wood, color: [0.75, 0.58, 0.38]}, acoustic: {model: plate}}

scenes:
  - name: pickplace
    objects:
      - {object: plate, position: [0.62, -0.22]}
      - {object: tray, position: [0.64, 0.03], yaw: 90}
      - {object: board, position: [0.62, 0.31], yaw: 90}
      - {object: wooden-cup, position: [0.38, -0.28]}
      - {object: ceramic-cup, position: [0.38, -0.14]}
      - {object: plastic-cup, position: [0.40, 0.0]}
      - {object: glass-cup, position: [0.38, 0.14]}
      - {object: metal-cup, position: [0.40, 0.28]}
      - {object: rubber-ball, position: [0.48, -0.02]}
