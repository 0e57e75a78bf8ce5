"""spacewarp for Blender: apply any spacewarp recipe to the selected meshes,
non-destructively, as shape keys.

* Object ▸ Apply spacewarp recipe (also in the 3D view's sidebar, tab
  "spacewarp"): the recipe from a ``.toml`` file or a text block becomes a
  shape key named after it; a stepped recipe (sweepers, repaired DMFFD, …) can
  become one key per step, keyed frame by frame. Recipes that change the
  topology (surface kinds, the adaptive surface) make a new object instead.
* The sidebar panel lists the recipe's entries with their parameters (names,
  units and defaults from spacewarp's catalogue), editable, re-applies them,
  and draws the recipe's handles in the viewport while it is open.

Errors (a bad recipe, a parameter out of range) are reported with their file,
line or field; the mesh is left as it was, and Blender's undo restores the
state before the operator.
"""

from __future__ import annotations

import json
import time

import bpy
from bpy.props import BoolProperty, CollectionProperty, PointerProperty, StringProperty

from . import core

_state = {"segments": None, "panel_drawn": 0.0, "handler": None}


def _panel_recipe(settings) -> tuple:
    """The recipe of the panel's edited entries, and its name."""
    import spacewarp

    deform = []
    for i, e in enumerate(settings.entries):
        entry = {"kind": e.kind}
        for p in e.params:
            if p.value.strip() in ("", "null"):
                continue
            try:
                entry[p.name] = json.loads(p.value)
            except json.JSONDecodeError:
                raise core.RecipeError(f"deform[{i}].{p.name}: `{p.value}` is not a value (write numbers, [lists], \"strings\", true/false)") from None
        deform.append(entry)
    d = {"deform": deform}
    if settings.adaptive_json:
        d["adaptive"] = json.loads(settings.adaptive_json)
    try:
        return spacewarp.Recipe.from_dict(d), settings.recipe_name or "spacewarp"
    except ValueError as e:
        raise core.RecipeError(f"{settings.recipe_name or 'panel'}: {e}") from None


def _remember_handles(recipe, obj, world: bool) -> None:
    try:
        _state["segments"] = core.handle_segments(recipe, obj, world)
    except ValueError:
        _state["segments"] = None


class SPACEWARP_PG_param(bpy.types.PropertyGroup):
    name: StringProperty(name="Name")
    value: StringProperty(name="Value", description="The parameter's value, as in a recipe (JSON)")
    doc: StringProperty(name="Doc")


class SPACEWARP_PG_entry(bpy.types.PropertyGroup):
    kind: StringProperty(name="Kind")
    section: StringProperty(name="Section")
    params: CollectionProperty(type=SPACEWARP_PG_param)


class SPACEWARP_PG_settings(bpy.types.PropertyGroup):
    recipe_path: StringProperty(name="Recipe", subtype="FILE_PATH", description="A spacewarp recipe (.toml)")
    text: PointerProperty(name="Text", type=bpy.types.Text, description="A text block holding a recipe (instead of a file)")
    world: BoolProperty(name="World space", description="Apply the recipe in world coordinates (default: the object's own)")
    per_step: BoolProperty(name="One key per step", description="Store a stepped deformation as one shape key per step, keyed frame by frame")
    show_handles: BoolProperty(name="Show handles", default=True, description="Draw the recipe's control structures while the panel is open")
    recipe_name: StringProperty(name="Name")
    adaptive_json: StringProperty(name="Adaptive")
    entries: CollectionProperty(type=SPACEWARP_PG_entry)


def _recipe_from(op, context) -> tuple:
    settings = context.scene.spacewarp
    if getattr(op, "use_panel", False):
        return _panel_recipe(settings)
    text = bpy.data.texts.get(op.text_name) if op.text_name else None
    if op.text_name and text is None:
        raise core.RecipeError(f"no text block named {op.text_name!r}")
    return core.load_recipe(op.filepath, text)


class SPACEWARP_OT_apply_recipe(bpy.types.Operator):
    """Apply a spacewarp recipe to the selected meshes, as a new shape key named after the recipe"""

    bl_idname = "object.spacewarp_apply_recipe"
    bl_label = "Apply spacewarp recipe"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Recipe", subtype="FILE_PATH", description="A spacewarp recipe (.toml)")
    filter_glob: StringProperty(default="*.toml", options={"HIDDEN"})
    text_name: StringProperty(name="Text block", description="Read the recipe from this text block instead of a file")
    use_panel: BoolProperty(name="From the panel", options={"HIDDEN"}, description="The recipe as edited in the sidebar panel")
    world: BoolProperty(name="World space", description="Apply the recipe in world coordinates (default: the object's own)")
    per_step: BoolProperty(name="One key per step", description="One shape key per step of a stepped deformation, keyed frame by frame")

    @classmethod
    def poll(cls, context):
        return any(o.type == "MESH" for o in context.selected_objects)

    def invoke(self, context, event):
        if self.filepath or self.text_name or self.use_panel:
            return self.execute(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        meshes = [o for o in context.selected_objects if o.type == "MESH"]
        if not meshes:
            self.report({"ERROR"}, "select one or more mesh objects")
            return {"CANCELLED"}
        # In Edit Mode the edits live in the edit mesh until Blender writes it
        # back (on leaving the mode), and it would then overwrite a key written
        # in between: leave the mode, so the edits reach the mesh, and come back.
        edit = context.mode == "EDIT_MESH"
        if edit:
            bpy.ops.object.mode_set(mode="OBJECT")
        try:
            return self._apply(context, meshes)
        finally:
            if edit:
                bpy.ops.object.mode_set(mode="EDIT")

    def _apply(self, context, meshes):
        # Every result is made before any is written: an error leaves every
        # mesh and its keys as they were.
        try:
            recipe, name = _recipe_from(self, context)
            if core.changes_topology(recipe):
                results = [(obj, core.deformed_mesh(obj, recipe, name, self.world)) for obj in meshes]
            else:
                results = [(obj, core.deformed_frames(obj, recipe, name, self.world, self.per_step)) for obj in meshes]
        except core.RecipeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        made = []
        for obj, result in results:
            if core.changes_topology(recipe):
                made.append(core.new_object(obj, *result, name).name)
            else:
                core.store_frames(obj, result, name, self.per_step)
        _remember_handles(recipe, meshes[0], self.world)
        if made:
            self.report({"INFO"}, f"{name} changes the topology: wrote new object(s) {', '.join(made)}")
        else:
            self.report({"INFO"}, f"{name}: shape key on {len(meshes)} object(s)")
        return {"FINISHED"}


class SPACEWARP_OT_load_recipe(bpy.types.Operator):
    """Read the recipe into the panel, its entries and parameters editable"""

    bl_idname = "object.spacewarp_load_recipe"
    bl_label = "Load recipe"

    def execute(self, context):
        s = context.scene.spacewarp
        try:
            recipe, name = core.load_recipe(s.recipe_path, s.text)
        except core.RecipeError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        s.entries.clear()
        s.recipe_name = name
        s.adaptive_json = json.dumps(recipe.to_dict().get("adaptive")) if "adaptive" in recipe.to_dict() else ""
        for e in core.entries(recipe):
            item = s.entries.add()
            item.kind = e["kind"]
            item.section = e["section"]
            for p in e["params"]:
                q = item.params.add()
                q.name = p["name"]
                q.doc = p["doc"]
                q.value = "" if p["value"] is None else json.dumps(p["value"])
        _remember_handles(recipe, context.active_object, s.world)
        return {"FINISHED"}


class SPACEWARP_PT_panel(bpy.types.Panel):
    bl_label = "spacewarp"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "spacewarp"

    def draw(self, context):
        _state["panel_drawn"] = time.monotonic()
        s = context.scene.spacewarp
        col = self.layout.column()
        col.prop(s, "recipe_path")
        col.prop(s, "text")
        col.operator(SPACEWARP_OT_load_recipe.bl_idname, icon="FILE_REFRESH")
        for i, e in enumerate(s.entries):
            box = col.box()
            box.label(text=f"deform[{i}]: {e.kind}  ({e.section})")
            for p in e.params:
                row = box.row()
                row.prop(p, "value", text=p.name)
                row.label(text="", icon="INFO")
        col.prop(s, "world")
        col.prop(s, "per_step")
        col.prop(s, "show_handles")
        op = col.operator(SPACEWARP_OT_apply_recipe.bl_idname, text="Apply" if s.entries else "Apply recipe file", icon="MOD_SIMPLEDEFORM")
        op.use_panel = bool(s.entries)
        op.world = s.world
        op.per_step = s.per_step
        if not s.entries:
            op.filepath = s.recipe_path
            op.text_name = s.text.name if s.text else ""


def _draw_handles() -> None:
    """Draws the recipe's handles while the panel is open (drawn in the last second)."""
    segs = _state["segments"]
    settings = getattr(bpy.context.scene, "spacewarp", None)
    if segs is None or not len(segs) or settings is None or not settings.show_handles:
        return
    if time.monotonic() - _state["panel_drawn"] > 1.0:
        return
    import gpu
    from gpu_extras.batch import batch_for_shader

    shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    batch = batch_for_shader(shader, "LINES", {"pos": [tuple(p) for p in segs.reshape(-1, 3)]})
    shader.uniform_float("color", (1.0, 0.55, 0.1, 1.0))
    batch.draw(shader)


def _menu(self, context):
    self.layout.operator(SPACEWARP_OT_apply_recipe.bl_idname, icon="MOD_SIMPLEDEFORM")


CLASSES = (SPACEWARP_PG_param, SPACEWARP_PG_entry, SPACEWARP_PG_settings, SPACEWARP_OT_apply_recipe, SPACEWARP_OT_load_recipe, SPACEWARP_PT_panel)


def register() -> None:
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Scene.spacewarp = PointerProperty(type=SPACEWARP_PG_settings)
    bpy.types.VIEW3D_MT_object.append(_menu)
    if not bpy.app.background:
        _state["handler"] = bpy.types.SpaceView3D.draw_handler_add(_draw_handles, (), "WINDOW", "POST_VIEW")


def unregister() -> None:
    if _state["handler"] is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_state["handler"], "WINDOW")
        _state["handler"] = None
    bpy.types.VIEW3D_MT_object.remove(_menu)
    del bpy.types.Scene.spacewarp
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
