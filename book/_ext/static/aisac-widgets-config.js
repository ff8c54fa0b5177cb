/* aisac-teach: glue for the embedded ipywidgets, loaded after require.js and
 * before the widget manager (nb_ipywidgets_js in _config.yml). */
(function () {
  "use strict";
  // 1. The widget manager computes where its fonts live from its RequireJS module
  //    URL; by default that is <page folder>/@jupyter-widgets/html-manager/dist/.
  //    Point the module at the vendored copy next to this file.
  var me = document.currentScript && document.currentScript.src;
  if (me && window.require && window.require.config) {
    var base = me.slice(0, me.lastIndexOf("/") + 1);
    window.require.config({
      paths: { "@jupyter-widgets/html-manager/dist": base + "aisac-vendor/html-manager" },
    });
  }
  // 2. ipywidgets typesets math in widget labels with MathJax 2's API
  //    (MathJax.Hub.Queue); the book loads MathJax 3. Bridge the one call it makes.
  function bridge() {
    var mj = window.MathJax;
    if (!mj || mj.Hub || typeof mj.typesetPromise !== "function") return;
    mj.Hub = {
      Queue: function () {
        Array.prototype.forEach.call(arguments, function (job) {
          if (!Array.isArray(job) || job[0] !== "Typeset") return;
          var el = job[2];
          var ready = (mj.startup && mj.startup.promise) || Promise.resolve();
          ready
            .then(function () { return mj.typesetPromise(el ? [el] : undefined); })
            .catch(function (err) { console.warn("MathJax typeset of a widget failed", err); });
        });
      },
    };
  }
  // MathJax 3 is a deferred script: it has replaced its configuration object by
  // the real MathJax when DOMContentLoaded fires (widgets render on "load").
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", bridge);
  else bridge();
})();
