// Loads a character GLB/VRM in three.js (GLTFLoader, in node) and prints, as
// JSON, what a viewer gets: each mesh object (name, skinned or not, morph
// target names, whether its material has a texture), the scene's size in
// metres, and, for one morph target set to weight 1, how far the vertex it
// moves most moves, with skinning and morphing applied as three.js draws it:
//   node three_character.mjs FILE TARGET_NAME
import { readFileSync } from "node:fs";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

// Node has no image decoding: textures load as 1×1 stand-ins (what is
// checked is that the material has one, not its pixels).
globalThis.self = globalThis;
globalThis.createImageBitmap = async () => ({ width: 1, height: 1, close() {} });
THREE.ImageBitmapLoader.prototype.load = function (url, onLoad) {
  setTimeout(() => onLoad({ width: 1, height: 1, close() {} }), 0);
  return {};
};

const [file, targetName] = process.argv.slice(2);
const bytes = readFileSync(file);
const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
new GLTFLoader().parse(buffer, "", (gltf) => {
  gltf.scene.updateMatrixWorld(true);
  const meshes = [];
  let moved = 0;
  gltf.scene.traverse((o) => {
    if (!o.isMesh) return;
    const dict = o.morphTargetDictionary || {};
    const names = Object.keys(dict).sort((a, b) => dict[a] - dict[b]);
    meshes.push({
      name: o.name, skinned: !!o.isSkinnedMesh, targets: names.length, first: names[0] ?? null,
      textured: !!(o.material && o.material.map),
    });
    if (targetName in dict) {
      const position = o.geometry.getAttribute("position");
      const before = new THREE.Vector3(), after = new THREE.Vector3();
      for (let i = 0; i < position.count; i++) {
        o.morphTargetInfluences.fill(0);
        o.getVertexPosition(i, before);
        o.morphTargetInfluences[dict[targetName]] = 1;
        o.getVertexPosition(i, after);
        moved = Math.max(moved, before.distanceTo(after));
      }
      o.morphTargetInfluences.fill(0);
    }
  });
  const size = new THREE.Box3().setFromObject(gltf.scene).getSize(new THREE.Vector3());
  console.log(JSON.stringify({
    meshes, size_m: [size.x, size.y, size.z], moved_m: moved,
    animations: gltf.animations.map((a) => a.name),
  }));
}, (e) => {
  console.error(`${file}: ${e}`);
  process.exit(1);
});
