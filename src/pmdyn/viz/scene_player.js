/* pmdyn scene player: replays the meshcat commands stored in a page written by pmdyn.viz.export_html.
 *
 * One copy serves every scene page (make scenes / pmdyn.viz.write_bundle put it beside meshcat.min.js).
 * The animation plays, looping, while the scene is on screen; it pauses while the scene is scrolled out of
 * view (a chapter with several scenes does not keep drawing them all in software) and stays on its first
 * frame when the reader asks the system for reduced motion. meshcat's "Open Controls" panel can still play it.
 */
(function () {
  "use strict";
  var pane = document.getElementById("meshcat-pane");
  var data = document.getElementById("pmdyn-scene");
  if (!pane || !data) return;
  if (typeof MeshCat === "undefined") {
    pane.className = "pmdyn-missing";
    pane.textContent = "The 3D viewer could not be loaded (meshcat.min.js is missing next to this page).";
    return;
  }
  var scene = JSON.parse(data.textContent);
  var viewer = new MeshCat.Viewer(pane);
  scene.commands.forEach(function (b64) {
    var s = atob(b64), bytes = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) bytes[i] = s.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  });
  var t = scene.target;  /* meshcat's camera frame is y-up: world (x, y, z) is (x, z, -y) there */
  viewer.controls.target.set(t[0], t[2], -t[1]);
  viewer.controls.update();
  viewer.set_dirty();
  window.pmdynViewer = viewer;

  var animator = viewer.animator;
  if (!animator || !animator.actions.length) return;
  var still = window.matchMedia && window.matchMedia("(prefers-reduced-motion: reduce)").matches;
  var visible = true;
  function update() {
    var wanted = visible && !still;
    if (wanted && !animator.playing) animator.play();
    if (!wanted && animator.playing) animator.pause();
    viewer.set_dirty();
  }
  if (still) update();
  if ("IntersectionObserver" in window) {
    new IntersectionObserver(function (entries) {
      visible = entries[entries.length - 1].isIntersecting;
      update();
    }).observe(pane);
  }
})();
