# The kitchen: five scenes experienced in order. Objects recur across scenes; later scenes mix
# familiar and new objects; scene 4 is cluttered. Look-alikes: the white ceramic and white plastic
# mugs share geometry and appearance (the paper's failure case). Multi-material: the glass jar's
# steel lid, the steel pot's plastic handle. Format: docs/scenes.md.
name: kitchen
description: mugs, plates, pots, jars and boards on a kitchen table
budget_per_scene: 20

objects:
  white-ceramic-mug:
    category: mug
    parts:
      - &mug-body
        name: body
        shape: cylinder
        size: [0.04, 0.10]
        offset: [0, 0, 0.05]
        material: ceramic
        appearance: &white-glaze {texture: glazed, color: [0.94, 0.94, 0.92]}
        acoustic: {model: shell, thickness: 0.005}
      - &mug-handle
        name: handle
        shape: box
        size: [0.018, 0.012, 0.065]
        offset: [0.049, 0, 0.055]
        material: ceramic
        appearance: *white-glaze
        acoustic: {model: bar}
  white-plastic-mug:
    category: mug
    parts:
      - {<<: *mug-body, material: plastic, acoustic: {model: shell, thickness: 0.003}}
      - {<<: *mug-handle, material: plastic}
  ceramic-plate:
    category: plate
    parts:
      - name: plate
        shape: cylinder
        size: [0.11, 0.015]
        offset: [0, 0, 0.0075]
        material: ceramic
        appearance: {texture: glazed, color: [0.9, 0.92, 0.95]}
        acoustic: {model: plate, thickness: 0.006}
  steel-pot:
    category: pot
    parts:
      - name: body
        shape: cylinder
        size: [0.085, 0.10]
        offset: [0, 0, 0.05]
        material: steel
        appearance: {texture: brushed-metal, color: [0.75, 0.76, 0.78]}
        acoustic: {model: shell, thickness: 0.0015}
      - name: handle
        shape: box
        size: [0.07, 0.022, 0.02]
        offset: [0.12, 0, 0.085]
        material: plastic
        appearance: {texture: glossy, color: [0.08, 0.08, 0.08]}
        acoustic: {model: bar}
  glass-jar:
    category: jar
    parts:
      - name: body
        shape: cylinder
        size: [0.045, 0.13]
        offset: [0, 0, 0.065]
        material: glass
        appearance: {texture: glass, color: [0.8, 0.9, 0.9]}
        acoustic: {model: shell, thickness: 0.004}
      - name: lid
        shape: cylinder
        size: [0.047, 0.018]
        offset: [0, 0, 0.139]
        material: steel
        appearance: {texture: painted, color: [0.75, 0.15, 0.12]}
        acoustic: {model: plate, thickness: 0.0008}
  glass-bottle:
    category: bottle
    parts:
      - name: body
        shape: cylinder
        size: [0.035, 0.18]
        offset: [0, 0, 0.09]
        material: glass
        appearance: {texture: glass, color: [0.3, 0.6, 0.35]}
        acoustic: {model: shell, thickness: 0.004}
  wooden-cutting-board:
    category: board
    parts:
      - name: board
        shape: box
        size: [0.28, 0.18, 0.02]
        offset: [0, 0, 0.01]
        material: wood
        appearance: {texture: wood, color: [0.72, 0.52, 0.32]}
        acoustic: {model: plate}
  wooden-bowl:
    category: bowl
    parts:
      - name: bowl
        shape: cylinder
        size: [0.075, 0.06]
        offset: [0, 0, 0.03]
        material: wood
        appearance: {texture: wood, color: [0.55, 0.36, 0.2]}
        acoustic: {model: shell, thickness: 0.008}
  plastic-bowl:
    category: bowl
    parts:
      - name: bowl
        shape: cylinder
        size: [0.075, 0.06]
        offset: [0, 0, 0.03]
        material: plastic
        appearance: {texture: glossy, color: [0.2, 0.45, 0.85]}
        acoustic: {model: shell, thickness: 0.0025}
  rubber-mat:
    category: mat
    parts:
      - name: mat
        shape: box
        size: [0.16, 0.12, 0.012]
        offset: [0, 0, 0.006]
        material: rubber
        appearance: {texture: matte, color: [0.65, 0.12, 0.12]}
        acoustic: {model: plate}
  aluminium-can:
    category: can
    parts:
      - name: body
        shape: cylinder
        size: [0.033, 0.12]
        offset: [0, 0, 0.06]
        material: aluminium
        appearance: {texture: painted, color: [0.85, 0.1, 0.1]}
        acoustic: {model: shell, thickness: 0.0003}

scenes:
  - name: kitchen-1
    objects:
      - {object: white-ceramic-mug, position: [0.42, -0.22], yaw: 90}
      - {object: steel-pot, position: [0.60, 0.18], yaw: 200}
      - {object: wooden-cutting-board, position: [0.62, -0.14], yaw: 0}
      - {object: glass-jar, position: [0.40, 0.05]}
      - {object: rubber-mat, position: [0.40, 0.28], yaw: 15}
  - name: kitchen-2
    objects:
      - {object: white-plastic-mug, position: [0.40, 0.22], yaw: 270}
      - {object: ceramic-plate, position: [0.60, -0.18]}
      - {object: plastic-bowl, position: [0.40, -0.12]}
      - {object: steel-pot, position: [0.64, 0.12], yaw: 160}
      - {object: glass-bottle, position: [0.38, 0.06]}
  - name: kitchen-3
    objects:
      - {object: white-ceramic-mug, position: [0.40, -0.06], yaw: 90}
      - {object: white-plastic-mug, position: [0.40, 0.08], yaw: 90}
      - {object: wooden-bowl, position: [0.62, 0.16]}
      - {object: aluminium-can, position: [0.42, -0.26]}
      - {object: rubber-mat, position: [0.40, 0.28], yaw: -10}
      - {object: ceramic-plate, position: [0.62, -0.14]}
  - name: kitchen-4
    objects:
      - {object: glass-jar, position: [0.40, -0.26]}
      - {object: plastic-bowl, position: [0.62, 0.20]}
      - {object: wooden-cutting-board, position: [0.64, -0.10], yaw: 90}
      - {object: aluminium-can, position: [0.36, 0.08]}
      - {object: glass-bottle, position: [0.48, -0.08]}
      - {object: white-ceramic-mug, position: [0.38, 0.27], yaw: 180}
      - {object: wooden-bowl, position: [0.48, 0.11]}
  - name: kitchen-5
    objects:
      - {object: steel-pot, position: [0.62, 0.20], yaw: 180}
      - {object: rubber-mat, position: [0.66, -0.22], yaw: 30}
      - {object: white-plastic-mug, position: [0.42, -0.31], yaw: 90}
      - {object: ceramic-plate, position: [0.50, -0.05]}
      - {object: glass-jar, position: [0.38, 0.12]}
      - {object: wooden-bowl, position: [0.34, -0.16]}
      - {object: aluminium-can, position: [0.44, 0.28]}
      - {object: plastic-bowl, position: [0.72, 0.0]}
