// A solution's title (sphinx-exercise) holds a link to its exercise, inside the title that
// sphinx-togglebutton makes clickable. A click on the link would reach togglebutton's handler,
// which finds no button under a link and throws. Stop the click at the link: it only follows it.
document.addEventListener("DOMContentLoaded", function () {
  document.querySelectorAll("div.solution .admonition-title a").forEach(function (link) {
    link.addEventListener("click", function (event) {
      event.stopPropagation();
    });
  });
});
