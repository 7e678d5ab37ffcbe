:- module(kb_compound,
          [ expand/3,               % +Run, +Index, -Texts:list
            primitive_parts/4,      % +Run, +Model:list, +Actions:list, -Parts:list
            compound_step/4,        % +Run, +Model:list, +Action, -Sub:list
            instruction_kind/2,     % +Instruction, -Kind
            in_rule_of/2            % +Instruction, :Goal
          ]).
:- use_module(library(lists), [nth1/3, append/3]).
:- use_module(library(apply), [maplist/3]).
:- use_module(library(error), [domain_error/2]).
:- use_module(settings, [kb_setting/2]).
:- use_module(world, [with_model/3]).
:- use_module(models, [model/3]).
:- use_module(language, [normal_instruction/3, instruction_text/2]).
:- use_module(shapes, [steps_shape/2]).
:- use_module(rulebase, [instruction_rule/2]).
:- use_module(rules, []).
:- use_module(run_state, [step/4, run_part/3, run_compound/2]).

:- meta_predicate in_rule_of(+, 0).

/** <module> Instructions made of others: the one compound expansion

An instruction defined by others (compound_action/2 in kb_rules) is carried
out as its parts, the instructions it stands for worked out in a model:
primitive_parts/4 is the one expansion, used by the monitor as it carries
one out (expand/3) and by the analysis that follows the program ahead
(kb_analysis: intended/2, walk/4, part_kinds/3). How deep compound actions
may nest is the setting max_compound_depth: past it, one expands to nothing.

(The recovery planner expands the compound actions of a rule's plan as it
plans them, kb_recovery: there a compound action's parts may be any
action, revise(F) or compute(K) say, each planned in the model the plan
leads to so far, and the nesting counts against max_recovery_depth, the
depth of the planner's search, with the goals nested in it.)
*/

%!  expand(+Run, +Index, -Texts:list) is det.
%
%   Program instruction Index is defined by others (compound_action/2):
%   its parts, worked out in CurrentModel, become steps of Source `part`
%   (1-based), each carried out and monitored like an instruction of its
%   own. Texts are the parts as the program would write them.
expand(Run, Index, Texts) :-
    step(Run, program, Index, I),
    model(Run, current, Current),
    (   primitive_parts(Run, Current, [I], Parts), Parts \== []
    ->  true
    ;   format(string(M), "compound action ~W gave no steps to carry out here", [I, [quoted(true), max_depth(4)]]),
        in_rule_of(I, domain_error(compound_action, M))
    ),
    retractall(run_part(Run, _, _)),
    retractall(run_compound(Run, _)),
    assertz(run_compound(Run, Index)),
    forall(nth1(K, Parts, P), assertz(run_part(Run, K, P))),
    maplist(instruction_text, Parts, Texts).

%!  primitive_parts(+Run, +Model:list, +Actions:list, -Parts:list) is semidet.
%
%   Parts are the instructions Actions stand for in Model, each normalised,
%   compound actions expanded (in Model) down to the instructions they are
%   made of, at most max_compound_depth inside one another. Fails when they
%   nest deeper.
%
%   @error what the rules of a compound action that gives no steps, or one
%   of a wrong shape, raise, naming the text that defines it (in_rule_of/2).
primitive_parts(Run, M, Actions, Parts) :-
    kb_setting(max_compound_depth, Max),
    primitive_parts_(Actions, Run, M, Parts, 0, Max).

primitive_parts_([], _, _, [], _, _).
primitive_parts_([A|As], Run, M, Parts, Depth, Max) :-
    Depth < Max,
    (   compound_step(Run, M, A, Sub)
    ->  D1 is Depth + 1,
        primitive_parts_(Sub, Run, M, P1, D1, Max)
    ;   in_rule_of(A, normal_instruction(Run, A, N)),
        P1 = [N]
    ),
    primitive_parts_(As, Run, M, P2, Depth, Max),
    append(P1, P2, Parts).

%!  compound_step(+Run, +Model:list, +Action, -Sub:list) is semidet.
%
%   Action is made of others in Model: Sub, the actions its knowledge
%   (compound_action/2) gives, checked to be a list of steps (an error of a
%   wrong shape names the text that defines it). The one reading of a
%   compound action, in a program (primitive_parts/4) and in a recovery plan
%   (kb_recovery), each with its own bound of how deep they nest.
compound_step(Run, M, A, Sub) :-
    with_model(Run, M, kb_rules:compound_action(A, Sub)), !,
    in_rule_of(A, steps_shape(A, Sub)).

%!  instruction_kind(+Instruction, -Kind) is det.
%
%   What the robot does for Instruction (the `op` of its robot_command/2:
%   `move` or `hand`), or `compound` for an instruction defined by others.
instruction_kind(I, Kind) :-
    (   clause(kb_rules:robot_command(I, Command), _), is_dict(Command)
    ->  Kind = Command.op
    ;   Kind = compound
    ).

%!  in_rule_of(+Instruction, :Goal)
%
%   As Goal; an error it raises about what the knowledge of Instruction
%   gave names the text that defines Instruction (`in_rules([Id], _)`).
in_rule_of(I, Goal) :-
    catch(Goal, error(Formal, Context),
          (   instruction_rule(I, Id)
          ->  throw(error(Formal, in_rules([Id], Context)))
          ;   throw(error(Formal, Context))
          )).
