// phyllo dashboard: live counters from the server's events, and the charts (uPlot).
"use strict";
(function () {
  function live() {
    if (!window.EventSource) return;
    var es = new EventSource("/api/events");
    var banner = document.getElementById("live-db");
    es.addEventListener("live", function (ev) {
      var d = JSON.parse(ev.data);
      Object.keys(d.jobs).forEach(function (k) { set(k, d.jobs[k]); });
      set("nodes", d.nodes_running);
      set("acquisition", d.acquisition);
      set("processing", d.processing);
      if (banner) banner.hidden = true;
    });
    es.addEventListener("db-error", function (ev) {
      if (banner) { banner.textContent = "database unreachable: " + ev.data; banner.hidden = false; }
    });
    function set(key, value) {
      var el = document.querySelector('[data-live="' + key + '"]');
      if (el) el.textContent = value;
    }
    // A browser opens at most six connections to one server: a stream left open by a page
    // kept in the back-forward cache would soon block the next pages. Close it on leaving.
    window.addEventListener("pagehide", function () { es.close(); });
  }

  function data(id) {
    var el = document.getElementById(id);
    return el ? JSON.parse(el.textContent) : null;
  }

  // Grey bands over the nights [start, end) (hours on the x axis).
  function nightShading(nights) {
    return {
      hooks: {
        drawClear: [function (u) {
          var ctx = u.ctx, top = u.bbox.top, h = u.bbox.height;
          ctx.save();
          ctx.fillStyle = "rgba(60, 60, 90, 0.12)";
          nights.forEach(function (n) {
            var x0 = u.valToPos(n[0], "x", true), x1 = u.valToPos(n[1], "x", true);
            var a = Math.max(x0, u.bbox.left), b = Math.min(x1, u.bbox.left + u.bbox.width);
            if (b > a) ctx.fillRect(a, top, b - a, h);
          });
          ctx.restore();
        }],
      },
    };
  }

  function width(el) { return Math.max(320, Math.min(900, el.clientWidth || 640)); }

  function plantCharts() {
    var d = data("plant-data");
    if (!d || !window.uPlot) return;
    var area = document.getElementById("chart-area");
    new uPlot({
      title: "Leaf-disc area", width: width(area), height: 260,
      plugins: [nightShading(d.nights)],
      scales: { x: { time: false } },
      axes: [{ label: "time (h)" }, { label: "area (mm²)" }],
      series: [{ label: "t (h)" },
        { label: "A2D (mm²)", stroke: "#3b528b", width: 2, points: { show: true } },
        { label: "A3D (mm²)", stroke: "#21918c", width: 2, points: { show: true } }],
    }, [d.t, d.a2d, d.a3d], area);
    var rgr = document.getElementById("chart-rgr");
    new uPlot({
      title: "Relative growth rate", width: width(rgr), height: 220,
      plugins: [nightShading(d.nights)],
      scales: { x: { time: false, range: [d.t[0], d.t[d.t.length - 1]] } },
      axes: [{ label: "time (h)" }, { label: "RGR (%/h)" }],
      series: [{ label: "t (h)" },
        { label: "RGR A2D (%/h)", stroke: "#3b528b" },
        { label: "RGR A3D (%/h)", stroke: "#21918c", width: 2 }],
    }, [d.rgr_t, d.rgr_a2d, d.rgr_a3d], rgr);
  }

  function throughputChart() {
    var d = data("runtime-data");
    var el = document.getElementById("chart-throughput");
    if (!d || !el || !window.uPlot) return;
    new uPlot({
      width: width(el), height: 200,
      axes: [{}, { label: "jobs per hour" }],
      series: [{ label: "hour" }, { label: "finished", stroke: "#21918c", fill: "rgba(33,145,140,0.2)", width: 2 }],
    }, [d.t, d.n], el);
  }

  window.phyllo = { plantCharts: plantCharts, throughputChart: throughputChart };
  if (document.readyState === "complete") live();
  else window.addEventListener("load", live);
})();
