# The playroom: toys of every material. Look-alikes: a red metal toy car and a red plastic toy car
# of the same shape and paint. Multi-material: the wooden train with steel wheels' axle bar, the
# ceramic piggy bank on a rubber foot. Scene 4 is cluttered. Format: docs/scenes.md.
name: playroom
description: blocks, balls, toy cars and jars on a play table
budget_per_scene: 20

objects:
  wooden-block:
    category: block
    parts:
      - name: block
        shape: box
        size: [0.06, 0.06, 0.06]
        offset: [0, 0, 0.03]
        material: wood
        appearance: {texture: painted, color: [0.95, 0.8, 0.15]}
        acoustic: {model: block}
  plastic-block:
    category: block
    parts:
      - name: block
        shape: box
        size: [0.064, 0.032, 0.04]
        offset: [0, 0, 0.02]
        material: plastic
        appearance: {texture: glossy, color: [0.1, 0.55, 0.2]}
        acoustic: {model: shell, thickness: 0.002}
  rubber-ball:
    category: ball
    parts:
      - name: ball
        shape: sphere
        size: [0.045]
        offset: [0, 0, 0.045]
        material: rubber
        appearance: {texture: matte, color: [0.2, 0.4, 0.9]}
        acoustic: {model: block}
  metal-toy-car:
    category: car
    parts:
      - &car-body
        name: body
        shape: box
        size: [0.12, 0.06, 0.035]
        offset: [0, 0, 0.03]
        material: steel
        appearance: &red-paint {texture: painted, color: [0.8, 0.1, 0.1]}
        acoustic: {model: shell, thickness: 0.001}
      - &car-cabin
        name: cabin
        shape: box
        size: [0.06, 0.05, 0.025]
        offset: [-0.01, 0, 0.06]
        material: steel
        appearance: *red-paint
        acoustic: {model: shell, thickness: 0.001}
  plastic-toy-car:
    category: car
    parts:
      - {<<: *car-body, material: plastic, acoustic: {model: shell, thickness: 0.002}}
      - {<<: *car-cabin, material: plastic, acoustic: {model: shell, thickness: 0.002}}
  wooden-train:
    category: train
    parts:
      - name: wagon
        shape: box
        size: [0.14, 0.06, 0.05]
        offset: [0, 0, 0.035]
        material: wood
        appearance: {texture: wood, color: [0.6, 0.4, 0.22]}
        acoustic: {model: block}
      - name: axle
        shape: box
        size: [0.012, 0.075, 0.012]
        offset: [0.045, 0, 0.008]
        material: steel
        appearance: {texture: brushed-metal, color: [0.6, 0.6, 0.62]}
        acoustic: {model: bar}
  ceramic-piggy-bank:
    category: figure
    parts:
      - name: body
        shape: sphere
        size: [0.055]
        offset: [0, 0, 0.07]
        material: ceramic
        appearance: {texture: glazed, color: [0.95, 0.6, 0.7]}
        acoustic: {model: shell, thickness: 0.005}
      - name: foot
        shape: cylinder
        size: [0.035, 0.016]
        offset: [0, 0, 0.008]
        material: rubber
        appearance: {texture: matte, color: [0.3, 0.3, 0.3]}
        acoustic: {model: block}
  glass-marble-jar:
    category: jar
    parts:
      - name: body
        shape: cylinder
        size: [0.05, 0.10]
        offset: [0, 0, 0.05]
        material: glass
        appearance: {texture: glass, color: [0.75, 0.85, 0.95]}
        acoustic: {model: shell, thickness: 0.004}
  plastic-cup:
    category: cup
    parts:
      - name: cup
        shape: cylinder
        size: [0.035, 0.08]
        offset: [0, 0, 0.04]
        material: plastic
        appearance: {texture: glossy, color: [0.95, 0.55, 0.1]}
        acoustic: {model: shell, thickness: 0.0015}
  tin-drum-toy:
    category: drum
    parts:
      - name: body
        shape: cylinder
        size: [0.07, 0.06]
        offset: [0, 0, 0.03]
        material: aluminium
        appearance: {texture: painted, color: [0.2, 0.65, 0.75]}
        acoustic: {model: shell, thickness: 0.0005}
  rubber-duck:
    category: figure
    parts:
      - name: body
        shape: sphere
        size: [0.04]
        offset: [0, 0, 0.04]
        material: rubber
        appearance: {texture: glossy, color: [0.98, 0.85, 0.1]}
        acoustic: {model: shell, thickness: 0.003}
      - name: head
        shape: sphere
        size: [0.025]
        offset: [0.025, 0, 0.09]
        material: rubber
        appearance: {texture: glossy, color: [0.98, 0.85, 0.1]}
        acoustic: {model: shell, thickness: 0.003}

scenes:
  - name: playroom-1
    objects:
      - {object: wooden-block, position: [0.40, -0.22], yaw: 20}
      - {object: rubber-ball, position: [0.62, 0.16]}
      - {object: metal-toy-car, position: [0.62, -0.14], yaw: 90}
      - {object: glass-marble-jar, position: [0.38, 0.06]}
      - {object: ceramic-piggy-bank, position: [0.42, 0.28]}
  - name: playroom-2
    objects:
      - {object: plastic-toy-car, position: [0.40, -0.20], yaw: 90}
      - {object: plastic-block, position: [0.62, 0.18], yaw: 30}
      - {object: wooden-train, position: [0.62, -0.14], yaw: 0}
      - {object: rubber-ball, position: [0.40, 0.08]}
      - {object: plastic-cup, position: [0.42, 0.28]}
  - name: playroom-3
    objects:
      - {object: metal-toy-car, position: [0.40, -0.08], yaw: 90}
      - {object: plastic-toy-car, position: [0.40, 0.10], yaw: 90}
      - {object: tin-drum-toy, position: [0.62, 0.16]}
      - {object: rubber-duck, position: [0.64, -0.16]}
      - {object: wooden-block, position: [0.40, 0.28], yaw: 0}
      - {object: glass-marble-jar, position: [0.42, -0.26]}
  - name: playroom-4
    objects:
      - {object: ceramic-piggy-bank, position: [0.62, -0.18]}
      - {object: plastic-block, position: [0.38, -0.24], yaw: 0}
      - {object: wooden-train, position: [0.50, 0.02], yaw: 90}
      - {object: rubber-duck, position: [0.66, 0.14]}
      - {object: plastic-cup, position: [0.38, 0.16]}
      - {object: tin-drum-toy, position: [0.38, -0.08]}
      - {object: rubber-ball, position: [0.54, 0.28]}
  - name: playroom-5
    objects:
      - {object: glass-marble-jar, position: [0.40, -0.24]}
      - {object: metal-toy-car, position: [0.62, -0.20], yaw: 0}
      - {object: plastic-toy-car, position: [0.62, 0.02], yaw: 0}
      - {object: wooden-block, position: [0.40, 0.02], yaw: 45}
      - {object: ceramic-piggy-bank, position: [0.40, 0.24]}
      - {object: rubber-duck, position: [0.64, 0.24]}
      - {object: tin-drum-toy, position: [0.52, -0.08]}
