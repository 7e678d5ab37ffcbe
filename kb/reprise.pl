:- module(reprise,
          [ init_kb/0,
            add_rules/4,            % +Text, +Origin, +Version, -Result:dict
            load_models/3,          % +Run, +Decls, +Models:dict
            remove_rules/3,         % +Origin, +Version, -Result:dict
            rule_set_version/1,     % -Version
            set_rule_set_version/1, % +Version
            error_info/3,           % +Error, -Text:string, -Rule
            vocabulary/1,           % -Words:list(dict)
            sensor_strata/1,        % -Strata:list(list)
            syntax/1,               % -Rows:list(dict)
            check/3,                % +Decls:list(dict), +Instrs:list(dict), -Result:dict
            start_run/5,            % +Run, +Decls, +Instrs, +Readings:dict, -Models:dict
            end_run/1,              % +Run
            preconditions/4,        % +Run, +Source, +Index, -Result:dict
            expect/4,               % +Run, +Source, +Index, -Result:dict
            expand/3,               % +Run, +Index, -Texts:list
            sense/2,                % +Run, +Readings:dict
            observe/6,              % +Run, +Source, +Index, +Phase, +Readings:dict, -Result:dict
            watch/2,                % +Run, -Sensors:list
            look/3,                 % +Run, +Readings:dict, -Result:dict
            plan/2,                 % +Run, -Result:dict
            plan_failed/1,          % +Run
            revise/2,               % +Run, +Index
            verify/3,               % +Run, +Resume, -Result:dict
            models/2,               % +Run, -Models:dict
            models_since/3,         % +Run, +Generation, -Result
            differences/2,          % +Run, -Result:dict
            intended/2,             % +Run, -Intended:dict
            meant/2,                % +Run, -Meant:dict
            verdict/3,              % +Status, +World, -Verdict:dict
            walk/4,                 % +Decls, +Instrs, +Readings:dict, -Steps:list(dict)
            coverage/4,             % +Decls, +Instrs, +Strikes, -Report:list(dict)
            part_kinds/3,           % +Decls, +Instrs, -Kinds:list(list)
            places/2,               % +Decls, -Places:list(dict)
            setting/2,              % +Name, -Value
            query/4,                % +Run, +Text, +MaxAnswers, -Result:dict
            rules/1,                % -Rules:list(dict)
            rules/2,                % +Origin, -Rules:list(dict)
            rule_costs/2,           % +Run, -Costs:list(dict)
            limited/1,              % :Goal
            limited/4               % +Budget, :Goal, +Account, -Spent
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(lists), [member/2, nth1/3, append/3, reverse/2]).
:- use_module(library(apply), [maplist/3, exclude/3, include/3]).
:- use_module(library(yall), [(>>)/2, (>>)/3, (>>)/4]).
:- use_module(library(pairs), [pairs_values/2, group_pairs_by_key/2]).
:- use_module(library(error), [existence_error/2, domain_error/2]).
:- use_module(settings, [kb_setting/2]).
:- use_module(world, [declare_world/2, forget_world/1, with_model/3, position/2]).
:- use_module(models, [set_model/3, model/3, model_generation/2, changed_since/3,
                       forget_models/1, fact_attribute/2,
                       sensed_fact/1, sensor_fact/1, apply_postcondition/5,
                       touched_attributes/2, compare_models/5, update_fact/3, settle/4,
                       fact_text/2, fact_words/2, effect_fact/3]).
:- use_module(rulebase, [load_rules_file/2, error_text/2, error_rule/2, add_rules_text/5,
                         recovery_rule_for/5, rule_record/5, rule_text/2, remove_origin/3, rule_set_version/1,
                         instruction_rule/2, rule_public_id/2, rule_label/3,
                         set_rule_set_version/1]).
:- use_module(vocabulary, [vocabulary/4, rule_spent/3, forget_spent/1, depth_within/2]).
:- use_module(language, [syntax_table/1, program_terms/4, check_program/3,
                         normal_instruction/3, instruction_text/2]).
:- use_module(sensing, [readings_terms/2, interpret/4, interpret/5, sensor_watch/5,
                        sensor_strata/1 as strata]).
:- use_module(watch, [guards/6]).
:- use_module(shapes, [command_shape/2, steps_shape/2, fact_fits/2, finite/1]).
:- use_module(recovery, [plan_recovery/5, goal_holds/3, why_not/5]).
:- use_module(rules, []).
:- use_module(sandbox, [limited/1, limited/4, run_query/4]).
:- use_module(verdict, [meant/3, verdict/3]).

:- dynamic kb_loaded/0,
           run_instruction/3,        % Run, Index, Instruction
           run_goals/2,              % Run, Goals: what recovery must obtain
           run_suspended/5,          % Run, Source, Index, Before, After: what the program
                                     %   expected before and after the step it suspended
           run_plan/2,               % Run, plan(Goal, Steps, Resume, Proof)
           run_tried/2,              % Run, Steps of a plan that failed
           run_failed/2,             % Run, N: plans that did not work for these goals
           run_part/3,               % Run, K, the K-th part of a compound instruction
           run_compound/2,           % Run, Index: the program instruction those are parts of
           run_plan_start/2,         % Run, CurrentModel when the plan under way was made
           run_broken/2,             % Run, Goals: what a step of that plan found lost
           run_watch/2,              % Run, watch(...): what the step under way must keep, see watch/2
           run_unguarded/1.          % Run: the watch's rules gave no guards (look/3 tries no more)

/** <module> The knowledge base as the monitor sees it

This is the small set of predicates the Python bridge calls (through
janus). Data goes in and out as dicts, lists, strings and numbers; facts
and instructions come out as text in Prolog syntax. Everything a run
knows lives here, keyed by the run's id: its world, its program, its
three models, the goals of a recovery under way, the plan and the plans
that failed.

A monitoring cycle for one instruction (Source `program`, Index its
1-based position; Source `plan` for the steps of a recovery plan, `part`
for the parts of a compound instruction, see expand/3):

    preconditions(Run, program, 3, R)   % R.missing: unmet preconditions
    expect(Run, program, 3, R)          % R.command: what the robot does
    observe(Run, program, 3, during, Readings, R)   % while it moves
    observe(Run, program, 3, after, Readings, R)    % R.missing, R.unexpected
    plan(Run, R)                         % when something is missing
    verify(Run, retry, R)                % after the plan was carried out

    ?- init_kb, syntax(Rows), length(Rows, N).
    N = 4.
*/

%!  init_kb is det.
%
%   Loads the default knowledge base (once).
init_kb :-
    with_mutex(reprise_init,
               (   kb_loaded
               ->  true
               ;   module_property(reprise, file(Here)),
                   file_directory_name(Here, Dir),
                   directory_file_path(Dir, 'default_rules.pl', File),
                   load_rules_file(File, builtin),
                   assertz(kb_loaded)
               )).

%!  add_rules(+Text, +Origin, +Version, -Result:dict) is det.
%
%   Adds the clauses of Text, all or none, as rule set Version (see
%   kb_rulebase). Result has `ids`, `error` (`none` or a message naming
%   what is wrong and where) and `error_kind` (`none`, `syntax`,
%   `unsafe`, `clash` or `invalid`).
add_rules(Text, Origin, Version, _{ids: Ids, error: Message, error_kind: Kind}) :-
    add_rules_text(Text, Origin, Version, Ids, Error),
    (   Error = error(Kind, Message) -> true ; Kind = none, Message = none ).

%!  remove_rules(+Origin, +Version, -Result:dict) is det.
%
%   Removes the clauses added from Origin, all or none, as rule set
%   Version. Result has `removed` (true, or false when there were none)
%   and `error` and `error_kind` as add_rules/4 (`clash` when rules that
%   stay need them).
remove_rules(Origin, Version, _{removed: Removed, error: Message, error_kind: Kind}) :-
    remove_origin(Origin, Version, Error),
    (   Error == none -> Removed = @(true), Kind = none, Message = none
    ;   Error == not_found -> Removed = @(false), Kind = none, Message = none
    ;   Error = error(Kind, Message), Removed = @(false)
    ).

%!  error_info(+Error, -Text:string, -Rule) is det.
%
%   Text says what Error is; Rule is `none`, or the rule a limit cut off
%   (`id`, `kind`, `name`, `limit`).
error_info(E, Text, Rule) :-
    (   catch(error_text(E, Text0), _, fail) -> Text = Text0
    ;   Text = "the knowledge base failed, with an error it cannot describe"
    ),
    (   catch(error_rule(E, Rule0), _, fail) -> Rule = Rule0 ; Rule = none ).

%!  vocabulary(-Words:list(dict)) is det.
%
%   The rule vocabulary: `name`, `arity`, `category`, `summary`.
vocabulary(Words) :-
    findall(_{name: N, arity: A, category: C, summary: S}, vocabulary(N, A, C, S), Words).

%!  sensor_strata(-Strata:list(list)) is det.
%
%   The names of the sensor rules, stratum by stratum, in the order they
%   are applied.
sensor_strata(Strata) :-
    strata(S0),
    maplist([stratum(_, Names), Names]>>true, S0, Strata).

%!  load_models(+Run, +Decls:list(dict), +Models:dict) is det.
%
%   Sets up Run from a finished run's declarations and its three models
%   (fact texts, as models/2 gives them), so that it can be queried.
load_models(Run, DeclDicts, Models) :-
    end_run(Run),
    program_terms(DeclDicts, [], Decls0, _),
    pairs_values(Decls0, Decls),
    declare_world(Run, Decls),
    forall(member(Which, [initial, expected, current]),
           ( get_dict(Which, Models, Texts),
             maplist([T, F]>>term_string(F, T, [module(kb_ops)]), Texts, Facts),
             set_model(Run, Which, Facts) )).

%!  syntax(-Rows:list(dict)) is det.
syntax(Rows) :-
    syntax_table(Rows).

%!  check(+Decls:list(dict), +Instrs:list(dict), -Result:dict) is det.
%
%   Result has `errors` (each with `line` and `message`), `instructions`,
%   the program as the knowledge base reads it, and `kinds`, what each
%   instruction does (`move`, `hand`, or `compound`).
check(DeclDicts, InstrDicts, _{errors: Errors, instructions: Texts, kinds: Kinds}) :-
    program_terms(DeclDicts, InstrDicts, Decls, Instrs),
    check_program(Decls, Instrs, Errors),
    findall(T, ( member(_-I, Instrs), instruction_text(I, T) ), Texts),
    findall(K, ( member(_-I, Instrs), instruction_kind(I, K) ), Kinds).

% What the robot does for I (the `op` of its robot_command/2), or
% `compound` for an instruction defined by others.
instruction_kind(I, Kind) :-
    (   clause(kb_rules:robot_command(I, Command), _), is_dict(Command)
    ->  Kind = Command.op
    ;   Kind = compound
    ).

%!  start_run(+Run, +Decls, +Instrs, +Readings:dict, -Models:dict) is det.
%
%   Sets up Run: its world from the declarations, its program, and
%   InitialModel = ExpectedModel = CurrentModel from the first readings.
start_run(Run, DeclDicts, InstrDicts, Readings, Models) :-
    end_run(Run),
    forget_spent(Run),
    program_terms(DeclDicts, InstrDicts, Decls0, Instrs0),
    pairs_values(Decls0, Decls),
    declare_world(Run, Decls),
    pairs_values(Instrs0, Instrs),
    forall(nth1(I, Instrs, Instr),
           ( normal_instruction(Run, Instr, N), assertz(run_instruction(Run, I, N)) )),
    readings_terms(Readings, Rs),
    interpret(Run, Rs, [], Sensed),
    forall(member(W, [initial, expected, current]), set_model(Run, W, Sensed)),
    models(Run, Models).

%!  intended(+Run, -Intended:dict) is det.
%
%   What the program means to leave behind, when every instruction does
%   what it should, followed from InitialModel as ExpectedModel follows a
%   run (each instruction's postconditions anticipated in turn; one made of
%   others by its parts, worked out in the model it starts in): `places`,
%   where it puts parts down (the part_placed facts at the end, each
%   `_{frame: Text, at: [X, Y, Z]}`), and `held`, whether the hand ends
%   holding a part (object_held). Called as a run starts, it is what the
%   simulator's ground truth is held against at its end, whatever the
%   monitor saw on the way.
intended(Run, _{places: Places, held: Held}) :-
    model(Run, initial, M0),
    findall(I, run_instruction(Run, _, I), Is),
    foldl(anticipate_instruction(Run), Is, M0, M),
    findall(At, ( member(part_placed(_, At), M), acyclic_term(At) ), Ats0),
    sort(Ats0, Ats),
    findall(_{frame: Text, at: XYZ},
            ( member(At, Ats),
              place_xyz(Run, M, At, XYZ),
              fact_text(At, Text) ),
            Places),
    (   memberchk(object_held, M) -> Held = @(true) ; Held = @(false) ).

%!  meant(+Run, -Meant:dict) is det.
%
%   What the program of Run means to leave behind, the fixtures it fills
%   and whether the hand ends holding a part (kb_verdict:meant/3): what
%   verdict/3 holds the ground truth against.
meant(Run, Meant) :-
    intended(Run, Intended),
    meant(Run, Intended, Meant).

anticipate_instruction(Run, I, M0, M) :-
    (   primitive_parts(Run, M0, [I], Parts, 0) -> true ; Parts = [] ),
    foldl(anticipate_part(Run), Parts, M0, M).

% (The camera is not read on the way: a part the hand takes is no longer
% seen where it stood.)
anticipate_part(Run, I, M0, M) :-
    (   apply_postcondition(Run, I, M0, anticipate, M1)
    ->  (   memberchk(held_part = P, M1), \+ memberchk(held_part = P, M0)
        ->  exclude(seen_part(P), M1, M)
        ;   M = M1
        )
    ;   M = M0
    ).

seen_part(P, part_seen(P, _)).

%!  walk(+Decls, +Instrs, +Readings:dict, -Steps:list(dict)) is det.
%
%   What the program does to the parts when every instruction does what it
%   should, followed as intended/2 follows it, from the InitialModel that
%   Readings give (the cell at rest as the program declares it): one dict
%   for each step it carries out (each part of an instruction made of
%   others), with `index` (of the program instruction), `at` ([X, Y, Z],
%   where the hand is after it) and `does`: `grasps` (the hand comes to hold
%   a part), `lets_go` (the part it held is put down where the hand is, and
%   stays there to the end: `stays` true, or is taken again later: false),
%   `closes_on_nothing` or `none`; with `part` and `size` (declared) where a
%   part is concerned. What a cell check (sim/cell.py) holds against the
%   cell, before any run.
walk(DeclDicts, InstrDicts, Readings, Steps) :-
    thread_self(Me),
    format(atom(Run), "walk-~w", [Me]),       % a run of its own: calls may run at once
    setup_call_cleanup(
        start_run(Run, DeclDicts, InstrDicts, Readings, _),
        walk_run(Run, Steps),
        end_run(Run)).

walk_run(Run, Steps) :-
    model(Run, initial, M0),
    findall(K-I, run_instruction(Run, K, I), Is),
    foldl(walk_instruction(Run), Is, M0-[], M-Steps0),
    reverse(Steps0, Steps1),
    maplist(stays(M), Steps1, Steps).

walk_instruction(Run, K-I, M0-S0, M-S) :-
    (   primitive_parts(Run, M0, [I], Parts, 0) -> true ; Parts = [] ),
    foldl(walk_part(Run, K), Parts, M0-S0, M-S).

walk_part(Run, K, I, M0-S0, M-[Step-Put|S0]) :-
    anticipate_part(Run, I, M0, M),
    (   memberchk(arm = A, M), place_xyz(Run, M, A, XYZ) -> At = XYZ ; At = [] ),
    step_does(M0, M, Does, Part0, Put),
    Step0 = _{index: K, at: At, does: Does},
    (   Part0 == none
    ->  Step = Step0
    ;   fact_text(Part0, Part),               % a part's name, as a rule may have made it
        (   with_model(Run, M, kb_world:part_size(Part0, Size)), finite(Size)
        ->  true
        ;   Size = 0
        ),
        Step = Step0.put(_{part: Part, size: Size})
    ).

% Where place At is, when it is somewhere: three finite numbers (what rules
% make of places may be any term; what goes to Python is never one).
place_xyz(Run, M, At, [X, Y, Z]) :-
    acyclic_term(At),
    catch(with_model(Run, M, position(At, xyz(X, Y, Z))), error(_, _), fail),
    maplist(finite, [X, Y, Z]).

% What a step did to the parts, by what the model anticipates after it (and
% the part_placed fact it added, for a part let go).
step_does(M0, M, grasps, Part, none) :-
    \+ memberchk(object_held, M0), memberchk(object_held, M), !,
    (   memberchk(held_part = Part, M) -> true ; Part = a_part ).
step_does(M0, M, lets_go, Part, part_placed(Part, At)) :-
    member(part_placed(Part, At), M), \+ memberchk(part_placed(Part, At), M0), !.
step_does(M0, M, closes_on_nothing, none, none) :-
    memberchk(grasp_missed_at = X, M), \+ memberchk(grasp_missed_at = X, M0), !.
step_does(_, _, none, none, none).

% A part let go stays where it was put when the model at the end has it there.
stays(M, Step0-Put, Step) :-
    (   Step0.does == lets_go
    ->  (   memberchk(Put, M) -> S = @(true) ; S = @(false) ),
        Step = Step0.put(stays, S)
    ;   Step = Step0
    ).

%!  end_run(+Run) is det.
%
%   Forgets everything about Run.
end_run(Run) :-
    forget_spent(Run),
    forget_world(Run),
    forget_models(Run),
    retractall(run_instruction(Run, _, _)),
    retractall(run_goals(Run, _)),
    retractall(run_suspended(Run, _, _, _, _)),
    retractall(run_plan(Run, _)),
    retractall(run_tried(Run, _)),
    retractall(run_failed(Run, _)),
    retractall(run_part(Run, _, _)),
    retractall(run_compound(Run, _)),
    retractall(run_plan_start(Run, _)),
    retractall(run_broken(Run, _)),
    retractall(run_watch(Run, _)),
    retractall(run_unguarded(Run)).

% step(+Run, +Source, +Index, -Step): a program instruction or a plan step.
step(Run, program, I, Instr) :- !,
    (   run_instruction(Run, I, Instr) -> true
    ;   existence_error(instruction, I)
    ).
step(Run, plan, K, Step) :- !,
    (   run_plan(Run, plan(_, Steps, _, _)), nth1(K, Steps, Step) -> true
    ;   existence_error(plan_step, K)
    ).
step(Run, part, K, Step) :-
    (   run_part(Run, K, Step) -> true
    ;   existence_error(instruction_part, K)
    ).

%!  expand(+Run, +Index, -Texts:list) is det.
%
%   Program instruction Index is defined by others (compound_action/2):
%   its parts, worked out in CurrentModel, become steps of Source `part`
%   (1-based), each carried out and monitored like an instruction of its
%   own. Texts are the parts as the program would write them.
expand(Run, Index, Texts) :-
    step(Run, program, Index, I),
    model(Run, current, Current),
    (   primitive_parts(Run, Current, [I], Parts, 0), Parts \== []
    ->  true
    ;   format(string(M), "compound action ~W gave no steps to carry out here", [I, [quoted(true), max_depth(4)]]),
        in_rule_of(I, domain_error(compound_action, M))
    ),
    retractall(run_part(Run, _, _)),
    retractall(run_compound(Run, _)),
    assertz(run_compound(Run, Index)),
    forall(nth1(K, Parts, P), assertz(run_part(Run, K, P))),
    maplist(instruction_text, Parts, Texts).

primitive_parts(_, _, [], [], _).
primitive_parts(Run, M, [A|As], Parts, Depth) :-
    kb_setting(max_compound_depth, Max),
    Depth < Max,
    (   with_model(Run, M, kb_rules:compound_action(A, Sub))
    ->  in_rule_of(A, steps_shape(A, Sub)),
        D1 is Depth + 1,
        primitive_parts(Run, M, Sub, P1, D1)
    ;   in_rule_of(A, normal_instruction(Run, A, N)),
        P1 = [N]
    ),
    primitive_parts(Run, M, As, P2, Depth),
    append(P1, P2, Parts).

%!  preconditions(+Run, +Source, +Index, -Result:dict) is det.
%
%   Result.missing: the preconditions of the instruction that do not hold
%   in CurrentModel. For a program instruction they become the goals of a
%   recovery. Result.rules_version: the rule set the decision was made with.
preconditions(Run, Source, Index, _{missing: Texts, rules_version: Version}) :-
    rule_set_version(Version),
    step(Run, Source, Index, I),
    model(Run, current, Current),
    (   with_model(Run, Current, kb_rules:prec(I, Precs)) -> true ; Precs = [] ),
    exclude(goal_holds(Run, Current), Precs, Missing),
    maplist(fact_text, Missing, Texts),
    (   Missing \== [], Source \== plan
    ->  model(Run, expected, Before),         % the step has not begun: as the last left it
        new_goals(Run, suspended(Source, Index, Before, Before), Missing)
    ;   true
    ).

%!  expect(+Run, +Source, +Index, -Result:dict) is det.
%
%   InitialModel becomes CurrentModel, ExpectedModel the result of the
%   instruction's postconditions. Result has `text` and `command` (what
%   the robot must do: `op` move or hand, and its arguments), and `watch`:
%   the sensors to read while it runs (watch/2).
expect(Run, Source, Index, _{text: Text, command: Command, watch: Sensors}) :-
    step(Run, Source, Index, Step),
    (   Source == plan, plan_rule(Run, Id)      % a plan's step: its rule made it
    ->  catch(step_command(Run, Step, Text, Command), error(Formal, Context),
              throw(error(Formal, in_rules([Id], Context))))
    ;   step_command(Run, Step, Text, Command)
    ),
    watch_step(Run, Source, Index, Step, Sensors).

% The clause of the recovery rule whose plan is under way.
plan_rule(Run, Id) :-
    run_plan(Run, plan(_, _, _, Proof)),
    get_dict(rule, Proof, Name),
    rule_record(Id, recovery_rule, Name, _, _), !.

step_command(Run, I, Text, Command) :-
    model(Run, current, Current),
    set_model(Run, initial, Current),
    (   apply_postcondition(Run, I, Current, anticipate, Expected0)
    ->  exclude(percept, Expected0, Expected),
        set_model(Run, expected, Expected)
    ;   existence_error(postcondition, I)
    ),
    instruction_text(I, Text),
    (   with_model(Run, Current, kb_rules:robot_command(I, Command0)) -> true
    ;   format(string(M), "robot_command of ~W gave no command (it failed)", [I, [quoted(true), max_depth(4)]]),
        in_rule_of(I, domain_error(robot_command, M))
    ),
    in_rule_of(I, command_shape(I, Command0)),
    Command = Command0.

% An error Goal raises about what the knowledge of instruction I gave
% names the text that defines I.
in_rule_of(I, Goal) :-
    catch(Goal, error(Formal, Context),
          (   instruction_rule(I, Id)
          ->  throw(error(Formal, in_rules([Id], Context)))
          ;   throw(error(Formal, Context))
          )).


%!  sense(+Run, +Readings:dict) is det.
%
%   Reads the sensors into CurrentModel, comparing nothing (monitor modes
%   that check only preconditions, or none).
sense(Run, Readings) :-
    readings_terms(Readings, Rs),
    model(Run, current, Current0),
    remembered(Current0, Remembered),
    interpret(Run, Rs, Remembered, Sensed0),
    model(Run, expected, Expected),
    settle(Run, Expected, Sensed0, Sensed),
    append(Remembered, Sensed, Current),
    set_model(Run, current, Current).

%!  query(+Run, +Text, +MaxAnswers, -Result:dict) is det.
%
%   A read-only, sandboxed query against Run's models and the knowledge
%   base (kb_sandbox:run_query/4).
query(Run, Text, Max, Result) :-
    run_query(Run, Text, Max, Result).

%!  rules(-Rules:list(dict)) is det.
%
%   Every clause of the knowledge base: `id`, `kind`, `name`, `origin`,
%   `time` (when it was added, seconds since the epoch), `text` (as
%   written).
rules(Rules) :-
    findall(_{id: Id, kind: K, name: N, origin: O, time: T, text: Text},
            ( rule_record(Id, K, N, O, T), ( rule_text(Id, Text) -> true ; Text = "" ) ),
            Rules).

%!  rules(+Origin, -Rules:list(dict)) is det.
%
%   As rules/1, the clauses of Origin only (`builtin`, or an added text's id).
rules(Origin0, Rules) :-
    atom_string(Origin, Origin0),
    findall(_{id: Id, kind: K, name: N, origin: Origin, time: T, text: Text},
            ( rule_record(Id, K, N, Origin, T), ( rule_text(Id, Text) -> true ; Text = "" ) ),
            Rules).

%!  rule_costs(+Run, -Costs:list(dict)) is det.
%
%   What each text users added has cost Run since it started
%   (start_run/5), most first: `id` (as users know it), `inferences` (of
%   all its clauses: those spent while one was the innermost added rule
%   running; kb_vocabulary meters them), the `kind`, `name` and `label`
%   (`sensor_rule s1`, `knowing_that slow/0`) of its costliest clause, and
%   `clauses`: its five costliest, each with its `inferences`.
rule_costs(Run, Costs) :-
    findall(Public-(N-_{kind: K, name: Name, label: Label, inferences: N}),
            ( rule_spent(Run, Id, N), N > 0, rule_record(Id, K, Name, _, _),
              rule_public_id(Id, Public), rule_label(K, Name, Label) ),
            Pairs),
    msort(Pairs, Sorted),
    group_pairs_by_key(Sorted, ByText),
    findall(Sum-Text,
            ( member(Public-Clauses0, ByText),
              keysort(Clauses0, Ascending), reverse(Ascending, Clauses1),
              foldl([N-_, S0, S]>>(S is S0 + N), Clauses1, 0, Sum),
              Clauses1 = [_-Top|_],
              pairs_values(Clauses1, All),
              ( length(Shown, 5), append(Shown, _, All) -> true ; Shown = All ),
              Text = _{id: Public, kind: Top.kind, name: Top.name, label: Top.label,
                       inferences: Sum, clauses: Shown} ),
            Texts),
    keysort(Texts, Up),
    reverse(Up, Down),
    pairs_values(Down, Costs).

%!  setting(+Name, -Value) is det.
%
%   A named tolerance or limit of the knowledge base (kb_settings).
setting(Name, Value) :-
    kb_setting(Name, Value).

%!  observe(+Run, +Source, +Index, +Phase, +Readings:dict, -Result:dict) is det.
%
%   Reads the sensors into CurrentModel and compares it with what was
%   expected. Phase `during`: while the instruction runs, the watched facts
%   (watched_during/1) it does not change must stay as in InitialModel. Phase `after`:
%   CurrentModel must match ExpectedModel. Result has `missing` and
%   `unexpected`, and `rules_version`; for a program instruction a
%   discrepancy becomes the goals of a recovery.
observe(Run, Source, Index, Phase, Readings,
        _{missing: MT, unexpected: UT, rules_version: Version}) :-
    rule_set_version(Version),
    step(Run, Source, Index, I),
    readings_terms(Readings, Rs),
    model(Run, initial, Initial),
    % the sensor rules see what is remembered: before the instruction while
    % it runs, as it is expected to be after it
    (   Phase == during -> Context = Initial ; model(Run, expected, Context) ),
    remembered(Context, Known),
    interpret(Run, Rs, Known, Sensed0),
    (   Phase == during
    ->  (   run_watch(Run, watch(_, Source, Index, _, _, Watched, _, _)) -> true
        ;   watched_attributes(I, Watched)
        ),
        include(about_one_of(Watched), Initial, Target),
        settle(Run, Initial, Sensed0, Sensed),
        include(about_one_of(Watched), Sensed, Compared),
        remembered(Initial, Remembered)
    ;   model(Run, expected, Target),
        settle(Run, Target, Sensed0, Sensed),
        (   apply_postcondition(Run, I, Initial, sensed(Sensed), After) -> true ; After = Initial ),
        remembered(After, Remembered),
        Compared = Sensed
    ),
    append(Remembered, Sensed, Current),
    set_model(Run, current, Current),
    discrepancy(Run, Source, Target, Compared, Missing, Unexpected),
    maplist(fact_text, Missing, MT),
    maplist(fact_text, Unexpected, UT),
    (   Missing-Unexpected == []-[]
    ->  true
    ;   discrepancy_goals(Missing, Unexpected, Goals),
        (   Source \== plan
        ->  model(Run, expected, Meant),
            new_goals(Run, suspended(Source, Index, Initial, Meant), Goals)
        ;   plan_broke(Run, Goals)
        )
    ).

% What Compared lacks of Target and has beyond it; for a plan step, only
% what does not go toward the recovery's goals.
discrepancy(Run, Source, Target, Compared, Missing, Unexpected) :-
    compare_models(Run, Target, Compared, Missing0, Unexpected0),
    (   Source == plan
    ->  toward_goals(Run, Missing0, Unexpected0, Missing, Unexpected)
    ;   Missing = Missing0, Unexpected = Unexpected0
    ).

%!  watch(+Run, -Sensors:list) is det.
%
%   The watch of the step under way, worked out again with the rules in
%   force (look/3 says when they changed). While a step runs, the facts
%   about the watched attributes (watched_during/1) it does not change
%   must stay as in InitialModel. The watch holds those facts, the sensor
%   rules that decide them (kb_sensing:sensor_watch/5: found from the
%   rules, so a rule added while the run goes on is watched from then on)
%   and Sensors, the readings those rules read.
watch(Run, Sensors) :-
    (   run_watch(Run, W)
    ->  arg(2, W, Source), arg(3, W, Index)
    ;   existence_error(step_under_way, Run)
    ),
    step(Run, Source, Index, Step),
    watch_step(Run, Source, Index, Step, Sensors).

watch_step(Run, Source, Index, Step, Sensors) :-
    rule_set_version(Version),
    watched_attributes(Step, Watched),
    model(Run, initial, Initial),
    remembered(Initial, Known),
    sensor_watch(Run, Watched, Known, Plan, Sensors),
    include(about_one_of(Watched), Initial, Target),
    retractall(run_watch(Run, _)),
    retractall(run_unguarded(Run)),
    assertz(run_watch(Run, watch(Version, Source, Index, Plan, Known, Watched, Initial,
                                 Target))).

%!  look(+Run, +Readings:dict, -Result:dict) is det.
%
%   The test made at every physics step while a step runs: whether the
%   watch's rules, applied to Readings (of the watch's sensors), make the
%   watched facts differ from what the step must keep, as observe/6 in
%   phase `during` would find them. Result.verdict is 0 (they do not), 1
%   (they do: observe/6 says how, and starts the recovery) or 2 (the rules
%   changed since the watch was made: watch/2 makes it again). With
%   verdict 0, Result.guards are the tests of the readings that say when
%   the outcome may change (kb_watch:guards/6), or `none`: then none are
%   sought again until the watch is made again (the next step, or new rules),
%   so a step whose rules the guards cannot follow pays for one attempt.
look(Run, Readings, _{verdict: Verdict, guards: Guards}) :-
    run_watch(Run, watch(Version, Source, _, Plan, Known, Watched, Initial, Target)),
    (   rule_set_version(Version)
    ->  readings_terms(Readings, Rs),
        interpret(Run, Plan, Rs, Known, Sensed0),
        settle(Run, Initial, Sensed0, Sensed),
        include(about_one_of(Watched), Sensed, Compared),
        discrepancy(Run, Source, Target, Compared, Missing, Unexpected),
        (   Missing-Unexpected == []-[]
        ->  Verdict = 0,
            (   run_unguarded(Run)
            ->  Guards = none             % as the first time, for the rest of the step
            ;   guards(Run, Plan, Watched, Readings, Known, Guards),
                (   Guards == none -> assertz(run_unguarded(Run)) ; true )
            )
        ;   Verdict = 1, Guards = none
        )
    ;   Verdict = 2, Guards = none
    ).

% The attributes watched while Step runs: those it does not change.
watched_attributes(Step, Watched) :-
    touched_attributes(Step, Touched),
    findall(A, ( kb_rules:watched_during(A), \+ memberchk(A, Touched) ), Watched).

about_one_of(Attributes, F) :-
    fact_attribute(F, A),
    memberchk(A, Attributes).

% While a recovery plan is carried out, a change toward its goals is no
% trouble (the misplaced part nudged into its place as the hand comes down
% on it), nor is a fact the plan is there to remove coming and going (the
% part at the edge of its place, seen in it and out of it through the
% camera's noise): the plan is judged when it ends. Only the rest counts.
toward_goals(Run, Missing0, Unexpected0, Missing, Unexpected) :-
    (   run_goals(Run, Goals) -> true ; Goals = [] ),
    exclude(wanted_gone(Goals), Missing0, Missing),
    exclude(wanted(Goals), Unexpected0, Unexpected1),
    exclude(wanted_gone(Goals), Unexpected1, Unexpected).

wanted_gone(Goals, F) :- memberchk(not F, Goals).
wanted(Goals, F) :- memberchk(F, Goals).

% A step of a recovery plan found the world worse than the plan began with
% (the part it held slipped out, say): when the plan is given up, what it
% broke is to be obtained too.
plan_broke(Run, Goals) :-
    (   run_plan_start(Run, Before)
    ->  include(goal_holds(Run, Before), Goals, Broken0),
        (   run_goals(Run, Wanted) -> true ; Wanted = [] ),
        exclude(against(Wanted), Broken0, Broken),
        retractall(run_broken(Run, _)),
        assertz(run_broken(Run, Broken))
    ;   true
    ).

% What sensors conclude but the semantics never speak of (fingers_stalled):
% CurrentModel shows it, ExpectedModel has no expectation about it.
percept(F) :-
    sensor_fact(F),
    \+ sensed_fact(F).

remembered(Model, Facts) :-
    exclude(sensor_fact, Model, Facts).

% What recovery must obtain: the missing facts, and the absence of
% unexpected facts about something else.
discrepancy_goals(Missing, Unexpected, Goals) :-
    maplist(fact_attribute, Missing, MAs),
    findall(not U, ( member(U, Unexpected), fact_attribute(U, A), \+ memberchk(A, MAs) ), Nots),
    append(Missing, Nots, Goals).

new_goals(Run, suspended(Source, Index, Before, After), Goals) :-
    retractall(run_suspended(Run, _, _, _, _)),
    assertz(run_suspended(Run, Source, Index, Before, After)),
    retractall(run_goals(Run, _)),
    retractall(run_plan(Run, _)),
    retractall(run_tried(Run, _)),
    retractall(run_failed(Run, _)),
    assertz(run_goals(Run, Goals)).

%!  plan(+Run, -Result:dict) is det.
%
%   Plans a recovery for Run's goals in its CurrentModel. Result.found is
%   true with `rule`, `goal`, `bindings`, `proof`, `steps` (texts),
%   `kinds` (of each step: `instruction`, `revise` or `stop`), `resume`
%   (`default`, `retry`, `next`, or `at` a program `label`); or false
%   with `reason`. Either way `rules_version` is the rule set searched.
plan(Run, Result0) :-
    rule_set_version(Version),
    plan_(Run, Result),
    Result0 = Result.put(rules_version, Version).

plan_(Run, Result) :-
    (   run_goals(Run, Goals) -> true ; Goals = [] ),
    model(Run, current, Current),
    findall(S, run_tried(Run, S), Tried),
    retractall(run_plan(Run, _)),
    (   Goals == []
    ->  Result = _{found: @(false), reason: "nothing to recover", goals: [], rules_tried: []}
    ;   plan_recovery(Run, Goals, Current, Tried, Plan)
    ->  Plan = plan(Goal, _, Resume, Proof),
        plan_in_bounds(Plan),
        assertz(run_plan(Run, Plan)),
        retractall(run_plan_start(Run, _)),
        retractall(run_broken(Run, _)),
        assertz(run_plan_start(Run, Current)),
        fact_text(Goal, GoalText),
        (   Resume = at(Label) -> ResumeText = at ; ResumeText = Resume, Label = "" ),
        Plan = plan(_, Steps, _, _),
        maplist(step_kind, Steps, Kinds),
        Result = _{found: @(true), rule: Proof.rule, goal: GoalText,
                   bindings: Proof.bindings, proof: Proof,
                   steps: Proof.steps, kinds: Kinds, resume: ResumeText,
                   label: Label}
    ;   why_not(Run, Goals, Current, Tried, Why),
        maplist(fact_text, Goals, GTs),
        Result = _{found: @(false), reason: Reason, goals: GTs, rules_tried: Why},
        (   run_failed(Run, Failed) -> true ; Failed = 0 ),
        no_plan_reason(Goals, Why, Failed, Reason)
    ).

% A plan holds what its rule made (a reason, a revised fact): nested more than
% max_fact_depth, it would be asserted with C code that no limit guards.
plan_in_bounds(plan(_, Steps, _, Proof)) :-
    kb_setting(max_fact_depth, Depth),
    get_dict(rule, Proof, Name),
    (   rule_record(Id, recovery_rule, Name, _, _) -> Rules = [Id] ; Rules = [] ),
    (   \+ depth_within(Steps, Depth)
    ->  format(string(M), "recovery rule ~w made a plan step nested more than ~D deep (max_fact_depth)",
               [Name, Depth]),
        throw(error(domain_error(fact_depth, M), in_rules(Rules, _)))
    ;   member(S, Steps), ( S = revise(F) ; S = forget(F) ),
        fact_fits(F, Problem), Problem \== none
    ->  format(string(M), "recovery rule ~w would have the model say ~w", [Name, Problem]),
        throw(error(domain_error(fact_form, M), in_rules(Rules, _)))
    ;   true
    ).

% Why nothing can be done, in words: what should be so, and why each rule
% that could have brought it about does not apply.
no_plan_reason(Goals, Why, Failed, Reason) :-
    maplist(fact_words, Goals, GoalWords),
    atomic_list_concat(GoalWords, ' and ', Wanted),
    (   Why == []
    ->  Rules = "no recovery rule is about that"
    ;   findall(T, ( member(W, Why), format(string(T), "~w: ~w", [W.rule, W.reason]) ), Ts),
        atomic_list_concat(Ts, '; ', Each),
        format(string(Rules), "no recovery rule applies (~w)", [Each])
    ),
    (   Failed =:= 0
    ->  After = ""
    ;   format(string(After), ", after ~d plan(s) that did not work", [Failed])
    ),
    format(string(Reason), "it should be that ~w, and ~w~w", [Wanted, Rules, After]).

step_kind(revise(_), revise) :- !.
step_kind(forget(_), revise) :- !.
step_kind(stop(_), stop) :- !.
step_kind(_, instruction).

%!  plan_failed(+Run) is det.
%
%   The plan under way did not work: it is not tried again until a goal is
%   met, and what one of its steps found lost that held when it began (the
%   part it held) joins the goals of the next plan.
plan_failed(Run) :-
    (   retract(run_plan(Run, plan(_, Steps, _, _)))
    ->  assertz(run_tried(Run, Steps)),
        (   retract(run_failed(Run, N0)) -> N is N0 + 1 ; N = 1 ),
        assertz(run_failed(Run, N))
    ;   true
    ),
    (   retract(run_broken(Run, Broken)), Broken \== [],
        retract(run_goals(Run, Goals0))
    ->  exclude(among(Goals0), Broken, New),
        append(Goals0, New, Goals),
        assertz(run_goals(Run, Goals))
    ;   true
    ).

% G undoes one of Goals (G is F and a goal is not F, or the other way).
against(Goals, G) :-
    (   G = (not F) -> memberchk(F, Goals) ; memberchk(not G, Goals) ).

among(Goals, G) :-
    member(B, Goals), B =@= G, !.

%!  revise(+Run, +Index) is det.
%
%   Carries out plan step Index, `revise(Fact)`: Fact replaces what
%   ExpectedModel and CurrentModel had about its attribute; or
%   `forget(Fact)`: both models drop Fact. What the program expected where
%   it resumes (run_suspended/5) is corrected the same way. Whether that
%   settles a goal, verify/3 says, once the sensors have been read again.
revise(Run, K) :-
    step(Run, plan, K, Step),
    (   Step = revise(F)
    ->  Correct = update_fact(F)
    ;   Step = forget(F)
    ->  Correct = exclude(==(F))
    ;   domain_error(model_correction, Step)
    ),
    forall(member(W, [expected, current]),
           ( model(Run, W, M0), call(Correct, M0, M), set_model(Run, W, M) )),
    % what the program expected where it resumes is corrected the same way
    (   retract(run_suspended(Run, Source, Index, Before0, After0))
    ->  call(Correct, Before0, Before), call(Correct, After0, After),
        assertz(run_suspended(Run, Source, Index, Before, After))
    ;   true
    ).

goal_about(A, G) :-
    (   G = (not F) -> true ; F = G ),
    fact_attribute(F, A).

%!  verify(+Run, +Resume, -Result:dict) is det.
%
%   After the plan was carried out: `succeeded` is true when every goal
%   holds in CurrentModel and the world is as the program expects where it
%   would resume (Resume: retry the suspended step, go on at the next, or
%   goto a label; see unlike_resumption/4); `goal_met` says whether the goal
%   the plan was for holds; `remaining` lists the goals still to obtain (the
%   goals of the next plan). When the goal was met, a plan that failed before
%   may be tried again: the world is not as it was when it failed (the
%   monitor bounds the attempts).
verify(Run, Resume, _{succeeded: Succeeded, goal_met: GoalMet, remaining: Texts}) :-
    run_plan(Run, plan(Goal, _, _, _)),
    run_goals(Run, Goals),
    model(Run, current, Current),
    (   settled(Run, Current, Goal)
    ->  GoalMet = @(true),
        exclude(settled(Run, Current), Goals, Remaining0),
        (   Remaining0 == []
        ->  unlike_resumption(Run, Resume, Current, Remaining)
        ;   Remaining = Remaining0
        ),
        retractall(run_goals(Run, _)),
        assertz(run_goals(Run, Remaining)),
        retractall(run_tried(Run, _)),
        ( Remaining == [] -> Succeeded = @(true) ; Succeeded = @(false) )
    ;   GoalMet = @(false),
        Remaining = Goals,
        Succeeded = @(false)
    ),
    maplist(fact_text, Remaining, Texts).

% resumed_step(+Run, +Source, +Index, -Step): the step at Index, the program
% instruction after a compound one past its last part, or `none` (the end).
resumed_step(Run, Source, Index, Step) :-
    (   Source == program, run_instruction(Run, Index, S) -> Step = S
    ;   Source == part, run_part(Run, Index, S) -> Step = S
    ;   Source == part, run_compound(Run, C), Next is C + 1, run_instruction(Run, Next, S)
    ->  Step = S
    ;   Step = none
    ).

% What still keeps the program from going on where it would resume (Resume:
% retry, next or goto): the facts the program expects before that step,
% about what is watched while a step runs (watched_during/1: the hand's
% opening is not, a wider one is no trouble) and the step does not itself
% change, and that CurrentModel does not bear out. A recovery that obtained
% its goals but left the world elsewhere (the part it went to put back still
% in the hand) is not done: what differs becomes the goals. A jump to a
% label is the rule's own say.
unlike_resumption(Run, Resume, Current, Goals) :-
    (   Resume \== goto,
        run_suspended(Run, Source, Index, Before, After)
    ->  (   Resume == retry
        ->  Expected = Before, resumed_step(Run, Source, Index, Step)
        ;   Expected = After, Next is Index + 1, resumed_step(Run, Source, Next, Step)
        ),
        (   Step == none
        ->  Touched = []                          % the end: all must be as expected
        ;   touched_attributes(Step, Touched)
        ),
        findall(A, ( kb_rules:watched_during(A), \+ memberchk(A, Touched) ), Kept),
        include(about_one_of(Kept), Expected, Meant),
        include(about_one_of(Kept), Current, Compared),
        compare_models(Run, Meant, Compared, Missing, Unexpected),
        discrepancy_goals(Missing, Unexpected, Goals)
    ;   Goals = []
    ).

% A goal holds in CurrentModel, or the plan settled it by revising the
% model, as CurrentModel bears out once the sensors are read again: a
% revision the sensors contradict (the hand holds a part, when they find it
% empty) settles nothing, and the goal stays for the next rule.
settled(Run, Current, Goal) :-
    (   goal_holds(Run, Current, Goal) -> true ; revised_goal(Run, Current, Goal) ).

revised_goal(Run, Current, Goal) :-
    run_plan(Run, plan(_, Steps, _, _)),
    member(revise(F), Steps),
    fact_attribute(F, A),
    goal_about(A, Goal),
    goal_holds(Run, Current, F), !.

%!  models(+Run, -Models:dict) is det.
%
%   The three models of Run, each a list of facts as text.
models(Run, _{initial: I, expected: E, current: C}) :-
    maplist(model_texts(Run), [initial, expected, current], [I, E, C]).

%!  models_since(+Run, +Generation, -Result) is det.
%
%   `none` while the models of Run are as they were at Generation;
%   otherwise `_{generation: G, models: Models}` with, as models/2 gives
%   them, only the models that changed after Generation.
models_since(Run, G0, Result) :-
    model_generation(Run, G),
    (   G =:= G0
    ->  Result = none
    ;   findall(Which-Texts,
                ( changed_since(Run, Which, G0), model_texts(Run, Which, Texts) ),
                Pairs),
        dict_pairs(Models, _, Pairs),
        Result = _{generation: G, models: Models}
    ).

%!  differences(+Run, -Result:dict) is det.
%
%   How CurrentModel differs from ExpectedModel now, as the monitor
%   compares them (sensed facts, within tolerances): `missing`, the facts
%   of ExpectedModel that CurrentModel lacks, and `unexpected`, those of
%   CurrentModel that ExpectedModel lacks, each a list of texts. The
%   dashboard marks them at each moment of a run it shows.
differences(Run, _{missing: M, unexpected: U}) :-
    maplist(run_model(Run), [expected, current], [Expected, Current]),
    compare_models(Run, Expected, Current, Missing, Unexpected),
    maplist(fact_text, Missing, M),
    maplist(fact_text, Unexpected, U).

run_model(Run, Which, Facts) :-
    (   model(Run, Which, Facts) -> true ; Facts = [] ).

model_texts(Run, Which, Texts) :-
    run_model(Run, Which, Facts),
    maplist(fact_text, Facts, Texts).

%!  coverage(+Decls, +Instrs, +Strikes, -Report:list(dict)) is det.
%
%   The knowledge gaps of a program, read from the knowledge alone. Strikes
%   has, for each instruction in order, the faults that can strike during
%   it: `_{fault: Type, threatens: [_{goal: G, when: W}, ...]}`, G a fact a
%   fault of Type can take from the world (text), W the fact that must be
%   expected then for it to (`true`: always). For each instruction:
%   `index`, `line`, `instruction`, `establishes` and `needs` (facts,
%   `_{fact, rules}`: the recovery rules whose goals could obtain it
%   again), `faults` (`_{fault, threatens: [_{fact, rules}]}`, the goals at
%   risk at that point of the program), `gaps` (the facts of those with no
%   rule) and `unrecoverable` (the facts established or needed that no rule
%   could obtain).
%
%   What is expected along the program is followed symbolically, from an
%   empty hand: each instruction's postconditions applied, a condition the
%   sensors settle taken as the expected model anticipates it (it holds).
coverage(DeclDicts, InstrDicts, Strikes, Report) :-
    program_terms(DeclDicts, InstrDicts, Decls0, Instrs),
    pairs_values(Decls0, Decls),
    thread_self(Me),
    format(atom(Run), "coverage-~w", [Me]),   % a world of its own: calls may run at once
    length(Instrs, N),
    length(Strikes, NS),
    must_be(oneof([N]), NS),
    setup_call_cleanup(
        declare_world(Run, Decls),
        once(coverage_rows(Run, 1, Instrs, Strikes, [clear_hand, arm = _, hand_opening = _],
                           Report)),
        forget_world(Run)).

coverage_rows(_, _, [], [], _, []).
coverage_rows(Run, K, [Line-I|Is], [S|Ss], Held0, [R|Rs]) :-
    instruction_coverage(Run, K, Line, I, S, Held0, Held, R),
    K1 is K + 1,
    coverage_rows(Run, K1, Is, Ss, Held, Rs).

instruction_coverage(Run, K, Line, I, Strikes, Held0, Held,
                     _{index: K, line: Line, instruction: Text, establishes: ET, needs: NT,
                       faults: FT, gaps: Gaps, unrecoverable: UT}) :-
    instruction_text(I, Text),
    (   clause(kb_rules:post(I, Effects), _) -> true ; Effects = [] ),
    findall(F, ( clause(kb_rules:post(I, Any), _), established(Any, F) ), Es0),
    sort(Es0, Es),
    with_model(Run, [], ( kb_rules:prec(I, Ps) -> true ; Ps = [] )),
    expected_after(Effects, Held0, Held),
    maplist(fact_rules, Es, ET),
    maplist(fact_rules, Ps, NT),
    append(Held0, Held, During),
    maplist(fault_coverage(During), Strikes, FT),
    findall(G, ( member(F, FT), member(T, F.threatens), T.rules == [], G = T.fact ), Gaps0),
    sort(Gaps0, Gaps),
    append(Es, Ps, All),
    include(unrecoverable, All, Us),
    maplist(fact_text, Us, UT).

fault_coverage(During, Strike, _{fault: Type, threatens: Ts}) :-
    atom_string(Type, Strike.fault),
    findall(T, ( member(Threat, Strike.threatens),
                 threat_at_risk(Threat, During, Goal),
                 fact_rules(Goal, T) ), Ts).

threat_at_risk(Threat, During, Goal) :-
    term_string(Goal, Threat.goal, [module(kb_ops)]),
    term_string(When, Threat.when, [module(kb_ops)]),
    (   When == true -> true ; expected_holds(When, During) ).

% The recovery rules (in the order they are tried) with a goal like F, found
% through the index of what their goals are about.
fact_rules(F, _{fact: Text, rules: Names}) :-
    fact_text(F, Text),
    findall(Name, ( recovery_rule_for([F], Name, to_obtain Gs when _ do _, _, _),
                    member(G, Gs), \+ G \= F ), Names0),
    list_to_set(Names0, Names).

%   expected_after(+Effects, +Held0, -Held): the facts expected after the
%   effects, followed symbolically (facts with unbound parts stand for any).
expected_after([], H, H).
expected_after([E|Es], H0, H) :-
    expected_effect(E, H0, H1),
    expected_after(Es, H1, H).

expected_effect(if C then T else Else, H0, H) :- !,
    (   expected_holds(C, H0) -> expected_after(T, H0, H) ; expected_after(Else, H0, H) ).
expected_effect(if C then T, H0, H) :- !,
    (   expected_holds(C, H0) -> expected_after(T, H0, H) ; H = H0 ).
expected_effect(add(F), H0, [G|H0]) :- !, copy_term(F, G).
expected_effect(upd(A = V), H0, [G|H]) :- !,
    exclude(may_be(A = _), H0, H),
    copy_term(A = V, G).
expected_effect(upd(F), H0, [G|H0]) :- !, copy_term(F, G).
expected_effect(del(F), H0, H) :- !,
    exclude(may_be(F), H0, H).
expected_effect(_, H, H).

may_be(F, X) :- \+ X \= F.

expected_holds(sensed(_), _) :- !.         % the expected model anticipates what sensors settle
expected_holds(knowing_that(_), _) :- !.
expected_holds(not C, H) :- !, \+ expected_holds(C, H).
expected_holds(C, H) :- member(X, H), may_be(C, X), !.

%!  part_kinds(+Decls, +Instrs, -Kinds:list(list)) is det.
%
%   For each instruction defined by others, what each of its parts does
%   (`move`, `hand`), as far as they can be worked out before a run (in an
%   empty model: a definition that reads the model, grab_object/2 say, is
%   known only as it runs); `[]` for the others.
part_kinds(DeclDicts, InstrDicts, Kinds) :-
    program_terms(DeclDicts, InstrDicts, Decls0, Instrs),
    pairs_values(Decls0, Decls),
    thread_self(Me),
    format(atom(Run), "parts-~w", [Me]),      % a world of its own: calls may run at once
    setup_call_cleanup(
        declare_world(Run, Decls),
        findall(K, ( member(_-I, Instrs), static_part_kinds(Run, I, K) ), Kinds),
        forget_world(Run)).

static_part_kinds(Run, I, Kinds) :-
    (   instruction_kind(I, compound),
        catch(primitive_parts(Run, [], [I], Parts, 0), error(_, _), fail),
        Parts \== []
    ->  maplist(instruction_kind, Parts, Kinds)
    ;   Kinds = []
    ).

%!  places(+Decls:list(dict), -Places:list(dict)) is det.
%
%   Every place the declarations name, where it is: each FRAME (`kind`
%   frame), each slot of each FEEDER (feeder_slot, with `slot` from 1 and
%   the `size` of its part) and each FIXTURE's top (fixture), with `name`,
%   `line` and `at` ([X, Y, Z]).
places(DeclDicts, Places) :-
    program_terms(DeclDicts, [], Decls0, _),
    pairs_values(Decls0, Decls),
    thread_self(Me),
    format(atom(Run), "places-~w", [Me]),     % a world of its own: calls may run at once
    setup_call_cleanup(
        declare_world(Run, Decls),
        findall(P, ( member(Line-D, Decls0), place(Run, Decls, Line, D, P) ), Places),
        forget_world(Run)).

place(Run, _, Line, frame(Name, _), _{kind: frame, name: Name, line: Line, at: [X, Y, Z]}) :-
    with_model(Run, [], position(Name, xyz(X, Y, Z))).
place(_, Decls, Line, feeder(Name, Part, xyz(X0, Y0, Z0), xyz(DX, DY, DZ), Count),
      _{kind: feeder_slot, name: Name, slot: K, size: Size, line: Line, at: [X, Y, Z]}) :-
    (   memberchk(part(Part, Size), Decls) -> true ; Size = 0 ),
    between(1, Count, K),
    X is X0 + (K - 1) * DX, Y is Y0 + (K - 1) * DY, Z is Z0 + (K - 1) * DZ.
place(_, _, Line, fixture(Name, xyz(X, Y, Z)), _{kind: fixture, name: Name, line: Line, at: [X, Y, Z]}).

instruction_coverage(Run, Line, I, _{line: Line, instruction: Text, establishes: ET,
                                     needs: NT, unrecoverable: UT}) :-
    instruction_text(I, Text),
    findall(F, ( clause(kb_rules:post(I, Effects), _), established(Effects, F) ), Es0),
    sort(Es0, Es),
    with_model(Run, [], ( kb_rules:prec(I, Ps) -> true ; Ps = [] )),
    append(Es, Ps, All),
    include(unrecoverable, All, Us),
    maplist(fact_text, Es, ET),
    maplist(fact_text, Ps, NT),
    maplist(fact_text, Us, UT).

% What an instruction's postcondition establishes: the facts it adds or updates.
established(Effects, F) :-
    member(Op, [add, upd]),
    effect_fact(Effects, Op, F).

unrecoverable(F) :-
    fact_rules(F, R),
    R.rules == [].

