"""The page's own script (plain JavaScript, no build step), written to ``DIR/_page/page.js``."""

SCRIPT = r"""/* jointlab report page: interactive time series (plotly, bundled beside the page), a time cursor
   shared by the plots and videos of an experiment, the comparison table's ranking and baseline,
   static figures full size on click, and data-loaded marks on every img/video. */
(function () {
  "use strict";
  var DATA = window.JL_DATA || {};
  var figs = {};      // experiment anchor -> [plot div, ...] (rendered)
  var cursor = {};    // experiment anchor -> t [s]
  var syncing = false;

  function mark(el, ok) { if (el.dataset.loaded !== "1") el.dataset.loaded = ok ? "1" : "0"; }
  document.querySelectorAll("img").forEach(function (img) {
    if (img.complete) mark(img, img.naturalWidth > 0);
    img.addEventListener("load", function () { mark(img, img.naturalWidth > 0); });
    img.addEventListener("error", function () { mark(img, false); });
  });
  document.querySelectorAll("video").forEach(function (v) {
    if (v.readyState >= 2) mark(v, true);
    v.addEventListener("loadeddata", function () { mark(v, v.readyState >= 2 && v.videoWidth > 0); });
    v.addEventListener("error", function () { mark(v, false); });
  });

  // --- time series -------------------------------------------------------------------------
  var KEYS = {
    q: {label: "q", unit: "rad", title: "joint positions q and targets q_d [rad]"},
    e: {label: "e", unit: "rad", title: "tracking errors e = q_d − q [rad]"},
    u: {label: "τ_m", unit: "N·m", limit: "torque", title: "motor torques τ_m [N·m]"},
    speed: {label: "K_r·q̇", unit: "rad/s", limit: "speed", title: "motor speeds K_r·q̇ [rad/s]"}
  };

  function unpack(b64) {  // base64 of little-endian float32 (jointlab.viz.page.series.packed)
    var bin = window.atob(b64), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Float32Array(bytes.buffer);
  }
  function column(run, key, j) {
    var memo = run.decoded = run.decoded || {}, name = key + (j === undefined ? "" : j);
    if (!(name in memo)) {
      var raw = j === undefined ? run.data[key] : (run.data[key] ? run.data[key][j] : undefined);
      memo[name] = raw === undefined ? null : unpack(raw);
    }
    return memo[name];
  }
  function times(run) { return column(run, "t"); }
  function series(run, key, j) {
    if (key === "speed") {
      var dq = column(run, "dq", j);
      if (!dq || !run.gear) return null;
      var g = run.gear[j];
      return dq.map(function (v) { return v * g; });
    }
    return column(run, key, j);
  }

  // One plotly figure per experiment: a group of n subplots (one a joint) per key of data-keys, every
  // time axis matched to the first, one legend. Each figure costs plotly a fixed ~30 ms besides its
  // traces (page.browser_cpu): one figure instead of one per key draws the same traces for less.
  function build(div) {
    if (div.dataset.rendered || !window.Plotly) return Promise.resolve();
    var exp = div.dataset.exp, d = DATA[exp];
    var keys = (div.dataset.keys || div.dataset.key || "").split(" ").filter(function (k) { return k in KEYS; });
    if (!d || !keys.length) { div.dataset.rendered = "0"; div.textContent = "no data for this experiment"; return Promise.resolve(); }
    var n = d.n, traces = [], annotations = [];
    var sub = Math.max(110, Math.min(170, 1200 / n)), gap = 14, head = 30, ticks = 34;
    var plotH = keys.length * (head + n * sub + (n - 1) * gap + ticks) - ticks;
    var layout = {
      height: plotH + 28 + 46, margin: {l: 70, r: 20, t: 28, b: 46}, hovermode: "closest",
      legend: {orientation: "h", y: 1.0, yanchor: "bottom", x: 0, font: {size: 11}},
      font: {family: "system-ui, sans-serif", size: 12}, plot_bgcolor: "#fff", paper_bgcolor: "#fff"
    };
    var y = plotH, limitShown = {};  // y: the top of the next group [px from the plot area's bottom]
    keys.forEach(function (key, g) {
      var spec = KEYS[key], lastGroup = g === keys.length - 1;
      var flagged = spec.limit ? d.runs.filter(function (run) { return run.flags && run.flags[spec.limit]; })
                                       .map(function (run) { return run.name; }) : [];
      annotations.push({text: "<b>" + spec.title + "</b>" + (flagged.length ? "  <span style=\"color:#c00\">⚠ beyond the drive: "
                                                                              + flagged.join(", ") + "</span>" : ""),
                        xref: "paper", yref: "paper", x: 0, y: y / plotH, xanchor: "left", yanchor: "top", showarrow: false,
                        font: {size: 12}, name: "title-" + key});
      y -= head;
      for (var j = 0; j < n; j++) {
        var idx = g * n + j, ax = idx === 0 ? "" : String(idx + 1), last = j === n - 1;
        layout["yaxis" + ax] = {domain: [(y - sub) / plotH, y / plotH],
                                title: {text: spec.label + "<sub>" + (j + 1) + "</sub> [" + spec.unit + "]", font: {size: 12}},
                                zeroline: false, gridcolor: "#e6e6e6", automargin: true};
        layout["xaxis" + ax] = {anchor: "y" + ax, showticklabels: last, gridcolor: "#e6e6e6",
                                title: last && lastGroup ? {text: "t [s]"} : undefined};
        if (idx > 0) layout["xaxis" + ax].matches = "x";
        y -= sub + (last ? ticks : gap);
        d.runs.forEach(function (run) {
          var values = series(run, key, j);
          if (!values) return;
          var beyond = spec.limit && run.flags && run.flags[spec.limit];
          traces.push({type: "scatter", mode: "lines", x: times(run), y: values, xaxis: "x" + ax, yaxis: "y" + ax, meta: key,
                       name: run.name + (beyond ? " ⚠ beyond drive" : ""), legendgroup: run.name, showlegend: idx === 0,
                       line: {color: run.colour, width: 1.4},
                       hovertemplate: run.name + "<br>t = %{x:.4g} s<br>" + spec.label + (j + 1) + " = %{y:.4g} " + spec.unit + "<extra></extra>"});
        });
        if (key === "q" && d.runs.length && d.runs[0].data.qd) {
          traces.push({type: "scatter", mode: "lines", x: times(d.runs[0]), y: column(d.runs[0], "qd", j), xaxis: "x" + ax, yaxis: "y" + ax,
                       meta: key, name: "q_d (target)", legendgroup: "__target", showlegend: j === 0, line: {color: "#000", width: 1, dash: "dash"},
                       hovertemplate: "q_d<br>t = %{x:.4g} s<br>q_d" + (j + 1) + " = %{y:.4g} rad<extra></extra>"});
        }
        var limits = spec.limit ? d.limits[spec.limit] : null;
        if (limits && d.runs.length) {
          var t = times(d.runs[0]), lim = limits[j], ends = [t[0], t[t.length - 1]];
          [lim, -lim].forEach(function (v, k) {
            traces.push({type: "scatter", mode: "lines", x: ends, y: [v, v], xaxis: "x" + ax, yaxis: "y" + ax, meta: key,
                         name: "drive limit ±" + lim.toPrecision(3) + " " + spec.unit, legendgroup: "__limit",
                         showlegend: j === 0 && k === 0 && !limitShown[spec.unit], line: {color: "#c00", width: 1, dash: "dot"},
                         hovertemplate: "drive limit " + v.toPrecision(3) + " " + spec.unit + "<extra></extra>"});
          });
          limitShown[spec.unit] = true;
        }
      }
    });
    layout.annotations = annotations;
    return window.Plotly.newPlot(div, traces, layout, {responsive: false, displaylogo: false, scrollZoom: false})
      .then(function () {
        div.dataset.rendered = "1";
        (figs[exp] = figs[exp] || []).push(div);
        var line = document.createElement("div");
        line.className = "cursor";
        div.appendChild(line);
        placeCursor(div, cursor[exp] === undefined ? d.t0 : cursor[exp]);
        div.on("plotly_afterplot", function () { placeCursor(div, parseFloat(div.dataset.cursor)); });
        div.on("plotly_click", function (ev) { if (ev && ev.points && ev.points.length) seek(exp, ev.points[0].x); });
        div.on("plotly_relayout", function (ev) { syncRange(exp, div, ev); });
        div.on("plotly_legendclick", function (ev) { return toggleGroup(exp, ev.data[ev.curveNumber].legendgroup); });
      });
  }

  function syncRange(exp, source, ev) {
    if (syncing || !ev) return;
    var update = null;
    Object.keys(ev).forEach(function (k) {
      var m = /^xaxis\d*\.range\[0\]$/.exec(k);
      if (m) update = {"xaxis.range": [ev[k], ev[k.replace("[0]", "[1]")]]};
      else if (/^xaxis\d*\.range$/.test(k)) update = {"xaxis.range": ev[k].slice()};
      else if (/^xaxis\d*\.autorange$/.test(k)) update = {"xaxis.autorange": true};
    });
    if (!update) return;
    syncing = true;
    var pending = (figs[exp] || []).filter(function (gd) { return gd !== source; })
      .map(function (gd) { return window.Plotly.relayout(gd, update); });
    Promise.all(pending).then(function () { syncing = false; }, function () { syncing = false; });
  }

  function toggleGroup(exp, group) {
    if (!group) return true;
    var visible = null;
    (figs[exp] || []).forEach(function (gd) {
      var idx = [];
      gd.data.forEach(function (tr, i) { if (tr.legendgroup === group) idx.push(i); });
      if (!idx.length) return;
      if (visible === null) visible = gd.data[idx[0]].visible === "legendonly" ? true : "legendonly";
      window.Plotly.restyle(gd, {visible: visible}, idx);
    });
    return false;
  }

  // The cursor is a thin element over the plot, moved by CSS (no redraw of the figure): its left edge
  // from the figure's x range and the plot area (plotly's drag layer, which spans the axes).
  function placeCursor(gd, t) {
    var line = gd.querySelector("div.cursor"), area = gd.querySelector(".nsewdrag");
    gd.dataset.cursor = String(t);
    if (!line || !area || !gd.layout.xaxis || !gd.layout.xaxis.range) return;
    var r = gd.layout.xaxis.range, box = area.getBoundingClientRect(), host = gd.getBoundingClientRect();
    var f = (t - r[0]) / (r[1] - r[0]);
    line.style.display = f >= 0 && f <= 1 ? "block" : "none";
    line.style.left = (box.left - host.left + f * box.width) + "px";
    line.style.top = (box.top - host.top) + "px";
    line.style.height = (gd.getBoundingClientRect().height - (box.top - host.top) - 40) + "px";
  }

  var pendingFrame = {};
  function setCursor(exp, t) {
    cursor[exp] = t;
    if (pendingFrame[exp]) return;
    pendingFrame[exp] = true;
    var apply = function () {
      pendingFrame[exp] = false;
      (figs[exp] || []).forEach(function (gd) {
        placeCursor(gd, cursor[exp]);
      });
      document.querySelectorAll('.cursor-readout[data-exp="' + exp + '"]').forEach(function (el) {
        el.textContent = "t = " + cursor[exp].toFixed(3) + " s";
      });
    };
    if (document.hidden) apply(); else window.requestAnimationFrame(apply);
  }

  function videos(exp) { return Array.prototype.slice.call(document.querySelectorAll('video[data-exp="' + exp + '"]')); }
  function t0(exp) { return DATA[exp] ? DATA[exp].t0 : 0; }

  function seek(exp, t) {
    videos(exp).forEach(function (v) {
      var target = Math.max(0, t - t0(exp));
      if (isFinite(v.duration)) target = Math.min(target, v.duration);
      v.currentTime = target;
    });
    setCursor(exp, t);
  }

  document.querySelectorAll("video[data-exp]").forEach(function (v) {
    var exp = v.dataset.exp;
    var follow = function () { setCursor(exp, t0(exp) + v.currentTime); };
    v.addEventListener("timeupdate", follow);
    v.addEventListener("seeked", follow);
  });
  document.querySelectorAll("button[data-play]").forEach(function (b) {
    b.addEventListener("click", function () {
      var exp = b.dataset.play, start = Math.max(0, (cursor[exp] || t0(exp)) - t0(exp));
      videos(exp).forEach(function (v) { v.currentTime = start; v.play(); });
    });
  });
  document.querySelectorAll("button[data-pause]").forEach(function (b) {
    b.addEventListener("click", function () { videos(b.dataset.pause).forEach(function (v) { v.pause(); }); });
  });

  // Plotly's own "responsive" mode redraws figures on unrelated events (a video seek cost a figure
  // redraw): the figures are resized here, once the window has stopped changing size.
  var resizing = null;
  window.addEventListener("resize", function () {
    window.clearTimeout(resizing);
    resizing = window.setTimeout(function () {
      Object.keys(figs).forEach(function (exp) { figs[exp].forEach(function (gd) { window.Plotly.Plots.resize(gd); }); });
    }, 200);
  });

  // --- plots drawn when they come near the screen --------------------------------------------
  var plots = Array.prototype.slice.call(document.querySelectorAll(".tsplot"));
  if ("IntersectionObserver" in window) {
    var seen = new IntersectionObserver(function (entries) {
      entries.forEach(function (en) { if (en.isIntersecting) { seen.unobserve(en.target); build(en.target); } });
    }, {rootMargin: "400px"});
    plots.forEach(function (p) { seen.observe(p); });
  } else {
    plots.forEach(build);
  }

  // --- comparison tables ----------------------------------------------------------------------
  function fmt(v) { return isFinite(v) ? Number(v.toPrecision(4)).toString() : "—"; }
  document.querySelectorAll("div.compare").forEach(function (box) {
    var metric = box.querySelector('select[data-role="metric"]'), base = box.querySelector('select[data-role="baseline"]');
    var body = box.querySelector("tbody"), head = box.querySelector("th.ratio");
    function value(tr) { return parseFloat(tr.dataset[metric.value.replace(/_(\w)/g, function (_, c) { return c.toUpperCase(); })]); }
    function update() {
      var rows = Array.prototype.slice.call(body.querySelectorAll("tr"));
      rows.sort(function (a, b) {
        var x = value(a), y = value(b);
        if (isNaN(x)) return isNaN(y) ? 0 : 1;
        if (isNaN(y)) return -1;
        return x - y;
      });
      var ref = rows.filter(function (tr) { return tr.dataset.name === base.value; })[0];
      var refv = ref ? value(ref) : NaN;
      rows.forEach(function (tr, k) {
        body.appendChild(tr);
        tr.querySelector("td.rank").textContent = String(k + 1);
        tr.querySelector("td.ratio").textContent = fmt(value(tr) / refv);
        tr.classList.toggle("baseline", tr === ref);
      });
      head.textContent = "÷ " + base.value + " [–]";
      head.title = metric.options[metric.selectedIndex].text + " over " + base.value + "'s";
    }
    metric.addEventListener("change", update);
    base.addEventListener("change", update);
    update();
  });

  // --- static figures full size on click -------------------------------------------------------
  var box = document.createElement("div");
  box.id = "lightbox";
  box.hidden = true;
  box.addEventListener("click", function () { box.hidden = true; box.textContent = ""; });
  document.addEventListener("keydown", function (ev) { if (ev.key === "Escape") { box.hidden = true; box.textContent = ""; } });
  document.body.appendChild(box);
  document.querySelectorAll("a.zoom").forEach(function (a) {
    a.addEventListener("click", function (ev) {
      ev.preventDefault();
      box.textContent = "";
      var img = document.createElement("img");
      img.src = a.getAttribute("href");
      img.alt = a.textContent || "figure";
      var cap = document.createElement("p");
      cap.textContent = decodeURIComponent(a.getAttribute("href")) + " (click or Esc to close)";
      box.appendChild(img);
      box.appendChild(cap);
      box.hidden = false;
    });
  });

  window.jointlab = {
    renderAll: function () { return Promise.all(plots.map(build)); },
    setCursor: setCursor, seek: seek,
    cursors: function (exp) { return (figs[exp] || []).map(function (gd) { return parseFloat(gd.dataset.cursor); }); },
    cursorPixels: function (exp) {
      return (figs[exp] || []).map(function (gd) { return parseFloat(gd.querySelector("div.cursor").style.left); });
    },
    figures: function (exp) { return (figs[exp] || []).slice(); }
  };
})();
"""
