// Loads a VRM with three.js and @pixiv/three-vrm (in node) and prints, as
// JSON, its expressions (presets and custom, by name) and, for each given
// expression set to 1, the largest morph influence it sets on each mesh:
//   node three_vrm.mjs FILE.vrm EXPRESSION...
import { readFileSync } from "node:fs";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import { VRMLoaderPlugin } from "@pixiv/three-vrm";

// Node has no image decoding: textures load as 1×1 stand-ins.
globalThis.self = globalThis;
globalThis.createImageBitmap = async () => ({ width: 1, height: 1, close() {} });
THREE.ImageBitmapLoader.prototype.load = function (url, onLoad) {
  setTimeout(() => onLoad({ width: 1, height: 1, close() {} }), 0);
  return {};
};

const [file, ...expressions] = process.argv.slice(2);
const bytes = readFileSync(file);
const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
const loader = new GLTFLoader();
loader.register((parser) => new VRMLoaderPlugin(parser));
loader.parse(buffer, "", (gltf) => {
  const vrm = gltf.userData.vrm;
  if (!vrm) throw new Error(`${file}: not read as a VRM`);
  const manager = vrm.expressionManager;
  const names = manager.expressions.map((e) => e.expressionName);
  const meshes = [];
  vrm.scene.traverse((o) => {
    if (o.isMesh && o.morphTargetInfluences) meshes.push(o);
  });
  const reached = {};
  for (const name of expressions) {
    for (const n of names) manager.setValue(n, 0);
    manager.setValue(name, 1);
    manager.update();
    reached[name] = Object.fromEntries(
      meshes.map((m) => [m.name, Math.max(0, ...m.morphTargetInfluences)]),
    );
  }
  console.log(JSON.stringify({
    version: vrm.meta?.metaVersion ?? null, expressions: names, reached,
    humanoid: Object.keys(vrm.humanoid?.humanBones ?? {}).length,
  }));
}, (e) => {
  console.error(`${file}: ${e}`);
  process.exit(1);
});
