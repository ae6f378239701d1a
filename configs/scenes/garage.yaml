# The garage: tools and containers on a workbench. Multi-material: the hammer (wooden handle, steel
# head) and the rubber mallet (rubber head, wooden handle). Look-alikes: a grey steel pipe and a
# grey plastic pipe of the same size and paint. Scene 4 is cluttered. Format: docs/scenes.md.
name: garage
description: tools, pipes, cans and containers on a workbench
budget_per_scene: 20

objects:
  hammer:
    category: tool
    parts:
      - name: handle
        shape: box
        size: [0.22, 0.028, 0.022]
        offset: [0, 0, 0.011]
        material: wood
        appearance: {texture: wood, color: [0.8, 0.62, 0.4]}
        acoustic: {model: bar}
      - name: head
        shape: box
        size: [0.03, 0.10, 0.03]
        offset: [0.12, 0, 0.015]
        material: steel
        appearance: {texture: brushed-metal, color: [0.45, 0.46, 0.5]}
        acoustic: {model: block}
  rubber-mallet:
    category: tool
    parts:
      - name: handle
        shape: box
        size: [0.20, 0.025, 0.022]
        offset: [0, 0, 0.011]
        material: wood
        appearance: {texture: wood, color: [0.62, 0.45, 0.28]}
        acoustic: {model: bar}
      - name: head
        shape: cylinder
        size: [0.03, 0.10]
        rotation: [90, 0, 0]
        offset: [0.125, 0, 0.03]
        material: rubber
        appearance: {texture: matte, color: [0.1, 0.1, 0.1]}
        acoustic: {model: block}
  wrench:
    category: tool
    parts:
      - name: wrench
        shape: box
        size: [0.20, 0.025, 0.008]
        offset: [0, 0, 0.004]
        material: steel
        appearance: {texture: brushed-metal, color: [0.7, 0.72, 0.74]}
        acoustic: {model: bar}
  steel-pipe:
    category: pipe
    parts:
      - &pipe
        name: pipe
        shape: cylinder
        size: [0.025, 0.24]
        rotation: [0, 90, 0]
        offset: [0, 0, 0.025]
        material: steel
        appearance: &grey-paint {texture: painted, color: [0.55, 0.56, 0.58]}
        acoustic: {model: shell, thickness: 0.002}
  plastic-pipe:
    category: pipe
    parts:
      - {<<: *pipe, material: plastic, acoustic: {model: shell, thickness: 0.003}}
  paint-can:
    category: can
    parts:
      - name: body
        shape: cylinder
        size: [0.06, 0.11]
        offset: [0, 0, 0.055]
        material: steel
        appearance: {texture: painted, color: [0.15, 0.35, 0.7]}
        acoustic: {model: shell, thickness: 0.0004}
      - name: lid
        shape: cylinder
        size: [0.058, 0.008]
        offset: [0, 0, 0.114]
        material: steel
        appearance: {texture: brushed-metal, color: [0.7, 0.7, 0.72]}
        acoustic: {model: plate, thickness: 0.0004}
  plastic-toolbox:
    category: box
    parts:
      - name: box
        shape: box
        size: [0.24, 0.13, 0.10]
        offset: [0, 0, 0.05]
        material: plastic
        appearance: {texture: glossy, color: [0.85, 0.15, 0.1]}
        acoustic: {model: shell, thickness: 0.003}
      - name: lid-handle
        shape: box
        size: [0.12, 0.025, 0.02]
        offset: [0, 0, 0.11]
        material: plastic
        appearance: {texture: glossy, color: [0.1, 0.1, 0.1]}
        acoustic: {model: bar}
  glass-screw-jar:
    category: jar
    parts:
      - name: body
        shape: cylinder
        size: [0.04, 0.11]
        offset: [0, 0, 0.055]
        material: glass
        appearance: {texture: glass, color: [0.85, 0.85, 0.8]}
        acoustic: {model: shell, thickness: 0.004}
  ceramic-tile:
    category: tile
    parts:
      - name: tile
        shape: box
        size: [0.15, 0.15, 0.009]
        offset: [0, 0, 0.0045]
        material: ceramic
        appearance: {texture: glazed, color: [0.35, 0.55, 0.6]}
        acoustic: {model: plate}
  terracotta-pot:
    category: pot
    parts:
      - name: pot
        shape: cylinder
        size: [0.06, 0.10]
        offset: [0, 0, 0.05]
        material: ceramic
        appearance: {texture: matte, color: [0.72, 0.38, 0.22]}
        acoustic: {model: shell, thickness: 0.008}
  wooden-plank:
    category: plank
    parts:
      - name: plank
        shape: box
        size: [0.30, 0.09, 0.025]
        offset: [0, 0, 0.0125]
        material: wood
        appearance: {texture: wood, color: [0.78, 0.66, 0.48]}
        acoustic: {model: bar}
  rubber-tyre:
    category: tyre
    parts:
      - name: tyre
        shape: cylinder
        size: [0.075, 0.05]
        offset: [0, 0, 0.025]
        material: rubber
        appearance: {texture: matte, color: [0.12, 0.12, 0.12]}
        acoustic: {model: block}

scenes:
  - name: garage-1
    objects:
      - {object: hammer, position: [0.42, -0.20], yaw: 10}
      - {object: paint-can, position: [0.62, 0.16]}
      - {object: wooden-plank, position: [0.62, -0.10], yaw: 90}
      - {object: glass-screw-jar, position: [0.38, 0.10]}
      - {object: rubber-tyre, position: [0.42, 0.28]}
  - name: garage-2
    objects:
      - {object: steel-pipe, position: [0.40, -0.22], yaw: 90}
      - {object: plastic-toolbox, position: [0.64, 0.14], yaw: 90}
      - {object: ceramic-tile, position: [0.62, -0.16], yaw: 20}
      - {object: wrench, position: [0.40, 0.08], yaw: 80}
      - {object: hammer, position: [0.40, 0.28], yaw: 0}
  - name: garage-3
    objects:
      - {object: steel-pipe, position: [0.42, -0.08], yaw: 0}
      - {object: plastic-pipe, position: [0.42, 0.08], yaw: 0}
      - {object: rubber-mallet, position: [0.62, 0.18], yaw: 0}
      - {object: terracotta-pot, position: [0.64, -0.16]}
      - {object: glass-screw-jar, position: [0.40, 0.27]}
      - {object: paint-can, position: [0.42, -0.27]}
  - name: garage-4
    objects:
      - {object: plastic-toolbox, position: [0.64, -0.14], yaw: 0}
      - {object: wrench, position: [0.38, -0.24], yaw: 90}
      - {object: terracotta-pot, position: [0.56, 0.12]}
      - {object: rubber-tyre, position: [0.68, 0.24]}
      - {object: ceramic-tile, position: [0.38, 0.18]}
      - {object: wooden-plank, position: [0.46, -0.08], yaw: 90}
      - {object: glass-screw-jar, position: [0.52, 0.29]}
  - name: garage-5
    objects:
      - {object: rubber-mallet, position: [0.40, -0.24], yaw: 0}
      - {object: plastic-pipe, position: [0.62, -0.22], yaw: 90}
      - {object: hammer, position: [0.40, 0.04], yaw: 10}
      - {object: paint-can, position: [0.64, 0.02]}
      - {object: ceramic-tile, position: [0.40, 0.26]}
      - {object: rubber-tyre, position: [0.64, 0.22]}
      - {object: steel-pipe, position: [0.74, -0.02], yaw: 90}
