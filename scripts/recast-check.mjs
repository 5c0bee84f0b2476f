// An independent check of PanoNav's shortest paths: builds a Recast/Detour navmesh of each
// scene with recast-navigation-js (the C++ Recast and Detour compiled to WebAssembly, npm
// `@recast-navigation/core` and `/generators` 0.43) from the triangles PanoNav loads, and
// compares, per episode, Detour's shortest path from the start to the nearest goal view point
// with PanoNav's.
//
//   cargo run -p panonav-sim --example navmesh_input -- EPISODES input.json
//   bash scripts/install-deps.sh --test     # npm packages into target/node-viewer
//   NODE_PATH=target/node-viewer/node_modules node scripts/recast-check.mjs input.json
//
// crates/sim/tests/recast_check.rs runs it on a generated two-storey set in every test run.
//
// The navmesh's agent is PanoNav's default embodiment (radius 0.18 m, height 0.88 m, climb
// 0.2 m), on Habitat's NavMeshSettings otherwise (cell 0.05 m, slope 45°); the cell height is
// 0.05 m, not Habitat's 0.2 m, so that the 0.2 m climb is not rounded. Prints a Markdown table
// and exits 1 when an episode differs by more than --tolerance (default 5 %).

import { createRequire } from 'node:module';
import { readFileSync, writeFileSync } from 'node:fs';
import { basename, join } from 'node:path';

const require = createRequire(import.meta.url);
const resolve = (name) => require.resolve(name, { paths: (process.env.NODE_PATH || '').split(':') });
const core = await import(resolve('@recast-navigation/core'));
const generators = await import(resolve('@recast-navigation/generators'));

const args = process.argv.slice(2);
const input = args.find((a) => !a.startsWith('--'));
const tolArg = args.find((a) => a.startsWith('--tolerance='));
const tolerance = tolArg ? Number(tolArg.split('=')[1]) : 0.05;
const chArg = args.find((a) => a.startsWith('--cell-height='));
// --export-dir=D: also save each navmesh built as D/<scene>.navmesh (Detour's MSET, version 1);
// --import-dir=D: query D/<scene>.navmesh (a navmesh written elsewhere) instead of building one
const dirArg = (name) => {
  const a = args.find((x) => x.startsWith(`--${name}=`));
  return a ? a.slice(name.length + 3) : null;
};
const exportDir = dirArg('export-dir');
const importDir = dirArg('import-dir');
const navmeshName = (scene) => basename(scene).replace(/\.(glb|gltf)$/, '') + '.navmesh';
if (!input) {
  console.error('usage: node scripts/recast-check.mjs INPUT.json [--tolerance=0.05]');
  process.exit(2);
}
await core.init();
const doc = JSON.parse(readFileSync(input, 'utf8'));

const cs = 0.05;
const ch = chArg ? Number(chArg.split('=')[1]) : 0.05;
const config = {
  cs,
  ch,
  walkableSlopeAngle: 45,
  walkableHeight: Math.ceil(0.88 / ch),
  walkableClimb: Math.floor(0.2 / ch + 1e-6),
  walkableRadius: Math.ceil(0.18 / cs),
  maxEdgeLen: 12 / cs,
  maxSimplificationError: 1.3,
  minRegionArea: 20,
  mergeRegionArea: 20,
  maxVertsPerPoly: 6,
  // detailSampleDist and detailSampleMaxError stay at the library's defaults: RecastDemo's
  // 6 cells (0.3 m) makes buildPolyMeshDetail fault in the WebAssembly build
};

const length = (path) => {
  let d = 0;
  for (let i = 1; i < path.length; i++) {
    const a = path[i - 1];
    const b = path[i];
    d += Math.hypot(b.x - a.x, b.y - a.y, b.z - a.z);
  }
  return d;
};

const queries = doc.scenes.map((s) => {
  const t0 = process.hrtime.bigint();
  if (importDir) {
    const bytes = new Uint8Array(readFileSync(join(importDir, navmeshName(s.scene))));
    const { navMesh } = core.importNavMesh(bytes);
    const ms = Number(process.hrtime.bigint() - t0) / 1e6;
    return { query: new core.NavMeshQuery(navMesh), ms, scene: s.scene, imported: true };
  }
  const { success, navMesh, error } = generators.generateSoloNavMesh(s.positions, s.indices, config);
  const ms = Number(process.hrtime.bigint() - t0) / 1e6;
  if (!success) {
    console.error(`${s.scene}: the navmesh build failed: ${error}`);
    process.exit(2);
  }
  if (exportDir) writeFileSync(join(exportDir, navmeshName(s.scene)), core.exportNavMesh(navMesh));
  return { query: new core.NavMeshQuery(navMesh), ms, scene: s.scene };
});

const half = { x: 0.3, y: 0.5, z: 0.3 };
const rows = [];
for (const ep of doc.episodes) {
  const { query } = queries[ep.scene];
  const start = { x: ep.start[0], y: ep.start[1], z: ep.start[2] };
  let best = Infinity;
  for (const v of ep.view_points) {
    const end = { x: v[0], y: v[1], z: v[2] };
    const { success, path } = query.computePath(start, end, { halfExtents: half, maxPathPolys: 4096, maxStraightPathPoints: 4096 });
    if (!success || path.length === 0) continue;
    const last = path[path.length - 1];
    // a path that stops short of the view point (a partial path) is not one to it
    if (Math.hypot(last.x - end.x, last.z - end.z) > 0.1 || Math.abs(last.y - end.y) > 0.3) continue;
    best = Math.min(best, length(path));
  }
  const ours = ep.panonav_shortest;
  const rel = ours != null && Number.isFinite(best) ? (ours - best) / best : NaN;
  rows.push({ id: ep.episode_id, tags: ep.tags.filter((t) => t.startsWith('storey') || t === 'cross-floor').join(' '), ours, detour: best, rel });
}

console.log(`| episode | tags | PanoNav (m) | Detour (m) | difference |`);
console.log(`|---|---|---:|---:|---:|`);
let worst = 0;
let bad = 0;
for (const r of rows) {
  const rel = Number.isFinite(r.rel) ? `${(100 * r.rel).toFixed(1)} %` : 'n/a';
  console.log(`| ${r.id} | ${r.tags} | ${r.ours == null ? '∞' : r.ours.toFixed(2)} | ${Number.isFinite(r.detour) ? r.detour.toFixed(2) : '∞'} | ${rel} |`);
  if (!Number.isFinite(r.rel) || Math.abs(r.rel) > tolerance) bad += 1;
  if (Number.isFinite(r.rel)) worst = Math.max(worst, Math.abs(r.rel));
}
for (const q of queries) console.log(`\nnavmesh of ${q.scene}: ${q.imported ? 'imported' : 'built'} in ${q.ms.toFixed(0)} ms (recast-navigation-js, WebAssembly)`);
console.log(`\n${rows.length - bad} of ${rows.length} episodes within ${(100 * tolerance).toFixed(0)} %; largest difference ${(100 * worst).toFixed(1)} %`);
process.exit(bad ? 1 : 0);
