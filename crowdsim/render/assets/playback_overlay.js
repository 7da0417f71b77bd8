// crowdsim playback: boots Meshcat from the inlined commands, then drives the overlay
// (readout of speed and commands, timeline with its marks, speed chart, follow / top camera).
(function () {
  function decode(s) {
    var bin = atob(s), n = bin.length, out = new Uint8Array(n);
    for (var i = 0; i < n; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  var pane = document.getElementById("meshcat-pane");
  var viewer = new MeshCat.Viewer(pane);
  window.viewer = viewer;
  var cmds = JSON.parse(document.getElementById("crowdsim-commands").textContent);
  for (var i = 0; i < cmds.length; i++) viewer.handle_command_bytearray(decode(cmds[i]));
  viewer.gui.open();
  if (viewer.gui.__folders.Scene) viewer.gui.__folders.Scene.close();

  var S = JSON.parse(document.getElementById("crowdsim-story").textContent);
  var rids = Object.keys(S.robots);
  var duration = Math.max(S.duration || viewer.animator.duration || 0, 1e-6);

  // -- time lookups on the env frames ------------------------------------------------------
  function frameAt(t) { // last frame with times[k] <= t
    var ts = S.times, lo = 0, hi = ts.length - 1;
    if (!ts.length) return -1;
    if (t <= ts[0]) return 0;
    while (lo < hi) {
      var mid = (lo + hi + 1) >> 1;
      if (ts[mid] <= t) lo = mid; else hi = mid - 1;
    }
    return lo;
  }
  function lerpAt(values, t) { // linear between frames (the viewer interpolates motion so)
    var k = frameAt(t);
    if (k < 0 || values[k] === null || values[k] === undefined) return null;
    var k1 = Math.min(k + 1, S.times.length - 1);
    if (k1 === k || values[k1] === null) return values[k];
    var w = (t - S.times[k]) / (S.times[k1] - S.times[k]);
    if (Array.isArray(values[k])) {
      if (values[k][0] === null || values[k1][0] === null) return values[k];
      return values[k].map(function (v, j) { return (1 - w) * v + w * values[k1][j]; });
    }
    return (1 - w) * values[k] + w * values[k1];
  }
  function stepAt(values, t) { // the command of step k holds over [t_k, t_k+1)
    var k = frameAt(t);
    while (k > 0 && (values[k] === null || values[k] === undefined)) k--;
    return k < 0 ? null : values[k];
  }

  // -- seeking -----------------------------------------------------------------------------
  function seekTo(t) {
    t = Math.max(0, Math.min(duration, t));
    viewer.animator.pause();
    viewer.animator.seek(t);
    viewer.animator.display_progress(t);
  }
  window.crowdsimSeek = seekTo;
  var timeline = document.getElementById("crowdsim-timeline");
  var chart = document.getElementById("crowdsim-chart");
  function fractionOf(ev, el) {
    var r = el.getBoundingClientRect();
    return (ev.clientX - r.left) / Math.max(r.width, 1);
  }
  timeline.addEventListener("click", function (ev) {
    var mark = ev.target.closest(".mark");
    seekTo(mark ? parseFloat(mark.dataset.time) : fractionOf(ev, timeline) * duration);
  });
  chart.addEventListener("click", function (ev) { seekTo(fractionOf(ev, chart) * duration); });

  // -- camera: follow Digit (default), top view, free --------------------------------------
  var camera = { mode: "follow", offset: null };
  var lead = rids.length ? S.robots[rids[0]] : null;
  function followOffset() { // behind, beside and above Digit (its body hides less of the path)
    var pts = lead ? lead.follow.filter(function (p) { return p[0] !== null; }) : [];
    var dx = 0, dz = 1;
    if (pts.length > 1) {
      dx = pts[pts.length - 1][0] - pts[0][0];
      dz = pts[pts.length - 1][1] - pts[0][1];
    }
    var n = Math.hypot(dx, dz) || 1;
    dx /= n; dz /= n;
    // 5.5 m back, 1.2 m to the side, 6 m up: steep enough to see the ground ahead of Digit,
    // the goal still ahead in the picture
    return [-5.5 * dx + 1.2 * dz, 6.0, -5.5 * dz - 1.2 * dx];
  }
  function setCamera(mode) {
    camera.mode = mode;
    var c = viewer.controls, cam = viewer.camera;
    if (mode === "follow") {
      camera.offset = followOffset();
      var p = lead ? lerpAt(lead.follow, viewer.animator.time) : null;
      if (p && p[0] !== null) {
        c.target.set(p[0], 0.8, p[1]);
        cam.position.set(p[0] + camera.offset[0], 0.8 + camera.offset[1], p[1] + camera.offset[2]);
      }
    } else if (mode === "top" && S.top) {
      var h = 0.8 * S.top.extent / Math.tan(0.5 * cam.fov * Math.PI / 180);
      c.target.set(S.top.x, 0.0, S.top.z);
      cam.position.set(S.top.x, h, S.top.z + 1e-3 * h); // x right, y up on the screen
    }
    c.update();
    viewer.set_dirty();
    var buttons = document.querySelectorAll("#crowdsim-camera button");
    for (var b = 0; b < buttons.length; b++) {
      buttons[b].classList.toggle("on", buttons[b].dataset.mode === mode);
    }
    window.crowdsimCamera = mode;
  }
  document.getElementById("crowdsim-camera").addEventListener("click", function (ev) {
    if (ev.target.dataset.mode) setCamera(ev.target.dataset.mode);
  });
  function follow(t) { // move target and camera together: the user's orbit and zoom stay
    if (camera.mode !== "follow" || !lead) return;
    var p = lerpAt(lead.follow, t);
    if (!p || p[0] === null) return;
    var c = viewer.controls, cam = viewer.camera;
    var dx = p[0] - c.target.x, dy = 0.8 - c.target.y, dz = p[1] - c.target.z;
    if (Math.abs(dx) + Math.abs(dy) + Math.abs(dz) < 1e-5) return;
    c.target.set(p[0], 0.8, p[1]);
    cam.position.set(cam.position.x + dx, cam.position.y + dy, cam.position.z + dz);
    viewer.set_dirty();
  }
  window.crowdsimFollow = function () { follow(viewer.animator.time); viewer.render(); };

  // -- the speed chart (static) and the cursor ---------------------------------------------
  var env = S.envelope || {};
  function drawChart() {
    var ratio = window.devicePixelRatio || 1;
    var w = chart.clientWidth, h = chart.clientHeight;
    chart.width = Math.round(w * ratio);
    chart.height = Math.round(h * ratio);
    var g = chart.getContext("2d");
    g.setTransform(ratio, 0, 0, ratio, 0, 0);
    g.clearRect(0, 0, w, h);
    if (!lead) return;
    var top = 0.2, vals = lead.speed.concat(lead.v_cmd, [env.v_max || 0]);
    for (var i = 0; i < vals.length; i++) if (vals[i] !== null) top = Math.max(top, vals[i]);
    var lo = Math.min(0, env.v_min === undefined ? 0 : env.v_min), hi = 1.15 * top;
    function X(t) { return w * t / duration; }
    function Y(v) { return h - 14 - (h - 20) * (v - lo) / (hi - lo); }
    g.font = "11px sans-serif";
    g.strokeStyle = "#bbb"; g.lineWidth = 1; g.fillStyle = "#555";
    for (var s = 0; s <= duration; s += duration > 30 ? 10 : 5) { // time ticks
      g.beginPath(); g.moveTo(X(s), h - 14); g.lineTo(X(s), h - 10); g.stroke();
      g.fillText(s + " s", Math.min(X(s) + 2, w - 30), h - 2);
    }
    [env.v_min, env.v_max].forEach(function (v) { // the envelope's speed bounds
      if (v === undefined) return;
      g.setLineDash([5, 4]); g.strokeStyle = "#777";
      g.beginPath(); g.moveTo(0, Y(v)); g.lineTo(w, Y(v)); g.stroke();
      g.setLineDash([]);
    });
    S.events.forEach(function (e) {
      g.strokeStyle = e.kind === "contact" ? "#e41a1c" : e.kind === "fall" ? "#111" : "#2ca02c";
      g.beginPath(); g.moveTo(X(e.time), 0); g.lineTo(X(e.time), h - 14); g.stroke();
    });
    function line(values, colour, width, step) { // step: each command holds for its step
      g.strokeStyle = colour; g.lineWidth = width; g.beginPath();
      var pen = false;
      for (var k = 0; k < values.length; k++) {
        if (values[k] === null) { pen = false; continue; }
        var x = X(S.times[k]), y = Y(values[k]);
        if (pen) g.lineTo(x, y); else g.moveTo(x, y);
        if (step && k + 1 < S.times.length) g.lineTo(X(S.times[k + 1]), y);
        pen = true;
      }
      g.stroke(); g.lineWidth = 1;
    }
    line(lead.v_cmd, "#ff7f0e", 1.5, true);
    line(lead.speed, "#1f2d86", 2, false);
    g.fillStyle = "#222";
    g.fillText("forward speed [m/s] of " + lead.name + ":", 4, 11);
    var x0 = 4 + g.measureText("forward speed [m/s] of " + lead.name + ":").width + 8;
    [["measured", "#1f2d86"], ["commanded", "#ff7f0e"], ["envelope (dashed)", "#777"]].forEach(
      function (item) {
        g.fillStyle = item[1]; g.fillRect(x0, 5, 14, 3); g.fillStyle = "#222";
        g.fillText(item[0], x0 + 18, 11); x0 += 26 + g.measureText(item[0]).width;
      });
    if (env.v_max !== undefined) g.fillText(env.v_max.toFixed(2), w - 28, Y(env.v_max) - 2);
  }
  drawChart();
  window.addEventListener("resize", drawChart);

  // -- per frame: time, readout, cursor, camera --------------------------------------------
  var label = document.getElementById("crowdsim-time");
  var readout = document.getElementById("crowdsim-readout");
  var cursor = document.getElementById("crowdsim-cursor");
  function fmt(v, d) { return v === null || v === undefined ? "-" : v.toFixed(d); }
  function signed(v, d) { return v === null || v === undefined ? "-" : (v >= 0 ? "+" : "") + v.toFixed(d); }
  function update() {
    var t = viewer.animator.time;
    label.textContent = "t = " + t.toFixed(1) + " s / " + duration.toFixed(1) + " s";
    var lines = [];
    rids.forEach(function (rid) {
      var r = S.robots[rid];
      var dth = stepAt(r.dth_cmd, t);
      lines.push(r.name + ": speed " + fmt(lerpAt(r.speed, t), 2) + " m/s, commanded "
        + fmt(stepAt(r.v_cmd, t), 2) + " m/s, heading change "
        + signed(dth, 3) + " rad/step (" + signed(dth === null ? null : dth * 180 / Math.PI, 1)
        + "\u00b0)");
    });
    readout.textContent = lines.join("\n");
    readout.style.whiteSpace = "pre-line";
    cursor.style.left = (100 * Math.min(t / duration, 1)) + "%";
    follow(t);
  }
  function tick() {
    update();
    requestAnimationFrame(tick);
  }
  setCamera("follow");
  update();
  window.crowdsimUpdate = update;
  tick();
  window.crowdsimReady = true;
})();
